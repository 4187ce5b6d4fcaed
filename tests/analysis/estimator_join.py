"""Take the estimator's hop of a recorded launch apart (tests/README.md, "Latency").

For every estimate: how long after the sweep's newest range (the estimate's cause_seq) the
epoch's odometry (stamped at the estimate's stamp) was published, and how long from the later
of the two to the estimate's publication. Medians, in µs, from the samples' monotonic stamps.

Usage (with the venv of tests/check_recordings.sh, which has the `mcap` readers):
    ~/.cache/uwbnav-venv/bin/python tests/analysis/estimator_join.py RUN.mcap
"""

import statistics
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str) -> None:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        ranges, odometry, estimates = {}, {}, []
        topics = ["uwb/range", "odom/wheel", "estimate/pose"]
        for _schema, channel, _message, sample in reader.iter_decoded_messages(topics=topics):
            h = sample.header
            if channel.topic == "uwb/range":
                ranges[h.seq] = h.publish_mono_ns
            elif channel.topic == "odom/wheel":
                odometry.setdefault(h.stamp_ns, h.publish_mono_ns)
            else:
                estimates.append((h.stamp_ns, h.cause_seq, h.publish_mono_ns))
    odometry_after, estimate_after = [], []
    for stamp, cause, published in estimates:
        r, o = ranges.get(cause), odometry.get(stamp)
        if r is not None and o is not None:
            odometry_after.append((o - r) / 1e3)
            estimate_after.append((published - max(o, r)) / 1e3)
    if not odometry_after:
        sys.exit(f"{path}: no estimate with both its range and its odometry recorded")
    later = sum(1 for x in odometry_after if x > 0) / len(odometry_after)
    print(f"epochs {len(odometry_after)}")
    print(
        f"odometry published after the newest range: p50 {statistics.median(odometry_after):.1f} us"
        f" (later in {100 * later:.0f} % of the epochs)"
    )
    print(
        "estimate published after the later of the two: "
        f"p50 {statistics.median(estimate_after):.1f} us"
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
