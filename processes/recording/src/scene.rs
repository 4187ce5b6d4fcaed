//! The scene in a recording: `/scene` as `foxglove_msgs/msg/SceneUpdate` and `/pose` as
//! `foxglove_msgs/msg/PoseInFrame`, CDR with `ros2msg` schemas, so that a recording opens in
//! Foxglove's 3D panel showing what the live view showed (anchors, the range circles of the
//! sweep, the estimate with its 1σ/2σ ellipses, the truth, the paths, the goal), and the file
//! stays a ros2-profile MCAP that rosbags and `mcap-ros2-support` read.
//!
//! Why here and not in `channels`: these channels are a picture of the samples, not samples;
//! nothing reads them back (`channels::decode` skips them like the ROS mirrors), and the
//! picture itself is decided in `uwbnav_scene`, the crate the live view draws from too. This
//! module only encodes it: the ROS 2 definitions of Foxglove's schemas (the `foxglove_msgs`
//! package's `.msg` files, dependencies concatenated after `=====` lines as rosbag2 writes
//! them) and serde structs in the same field order for CDR, onto which
//! `uwbnav_scene::scene_encoding!` maps the scene's primitives (the live view's mapping too).
//!
//! One scene update per estimate (the truth's 200 Hz would only repeat it), with every
//! entity in it, so that a viewer that seeks anywhere in the file sees the whole scene from
//! the one message it backfills. Its log and publish times are the estimate's, like the
//! mirrors'; the entities' stamps are pipeline time, like the mirrors' headers. The paths of a recording
//! keep a point every [`RECORDING_PATH_STEP`] (at most [`RECORDING_PATH_LEN`]), so that the
//! scene stays a few kB per update.

use serde::{Deserialize, Serialize};
use uwbnav_scene::{FRAME_MAP, LineKind, Rgba, SceneModel};
use uwbnav_types::LaunchFile;

use crate::channels::AnySample;
use crate::ros2::{
    self, POINT, POSE, Point, Pose, QUATERNION, Quaternion, TIME, Time, VECTOR3, Vector3,
    schema_text,
};
use crate::{RecordingWriter, WriteError};

/// Topic of the scene.
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the estimate as a Foxglove pose.
pub const TOPIC_POSE: &str = "/pose";
/// Schema name of [`SceneUpdate`].
pub const SCENE_UPDATE_SCHEMA: &str = "foxglove_msgs/msg/SceneUpdate";
/// Schema name of [`PoseInFrame`].
pub const POSE_IN_FRAME_SCHEMA: &str = "foxglove_msgs/msg/PoseInFrame";
/// A recorded path keeps a point this far from the last one, m.
pub const RECORDING_PATH_STEP: f64 = 0.1;
/// A recorded path keeps at most this many points.
pub const RECORDING_PATH_LEN: usize = 1000;

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `foxglove_msgs/Color`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Color {
    /// Red, 0..1.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// `foxglove_msgs/KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove_msgs/ArrowPrimitive` (not drawn; part of the entity's layout).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ArrowPrimitive {
    /// Pose.
    pub pose: Pose,
    /// Shaft length.
    pub shaft_length: f64,
    /// Shaft diameter.
    pub shaft_diameter: f64,
    /// Head length.
    pub head_length: f64,
    /// Head diameter.
    pub head_diameter: f64,
    /// Colour.
    pub color: Color,
}

/// `foxglove_msgs/CubePrimitive` and `foxglove_msgs/SpherePrimitive` (the same fields).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BoxPrimitive {
    /// Pose of the centre.
    pub pose: Pose,
    /// Size along x, y, z.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove_msgs/CylinderPrimitive`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CylinderPrimitive {
    /// Pose of the centre.
    pub pose: Pose,
    /// Size.
    pub size: Vector3,
    /// Scale of the bottom face.
    pub bottom_scale: f64,
    /// Scale of the top face.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// `foxglove_msgs/LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// 0 strip, 1 loop, 2 list.
    pub r#type: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Thickness, m.
    pub thickness: f64,
    /// Thickness in pixels.
    pub scale_invariant: bool,
    /// Points.
    pub points: Vec<Point>,
    /// Colour.
    pub color: Color,
    /// Per-point colours (none).
    pub colors: Vec<Color>,
    /// Indices (none).
    pub indices: Vec<u32>,
}

/// `foxglove_msgs/TriangleListPrimitive` (not drawn).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TriangleListPrimitive {
    /// Pose.
    pub pose: Pose,
    /// Points.
    pub points: Vec<Point>,
    /// Colour.
    pub color: Color,
    /// Per-point colours.
    pub colors: Vec<Color>,
    /// Indices.
    pub indices: Vec<u32>,
}

/// `foxglove_msgs/TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Pose of the text box's centre.
    pub pose: Pose,
    /// Faces the camera.
    pub billboard: bool,
    /// Font size.
    pub font_size: f64,
    /// Font size in pixels.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// Text.
    pub text: String,
}

/// `foxglove_msgs/ModelPrimitive` (not drawn).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelPrimitive {
    /// Pose.
    pub pose: Pose,
    /// Scale.
    pub scale: Vector3,
    /// Colour.
    pub color: Color,
    /// Use the model's own materials.
    pub use_embedded_materials: bool,
    /// URL.
    pub url: String,
    /// MIME type of `data`.
    pub mime_type: String,
    /// Embedded model.
    pub data: Vec<u8>,
}

/// `foxglove_msgs/SceneEntity`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Stamp (pipeline time).
    pub timestamp: Time,
    /// Frame.
    pub frame_id: String,
    /// Id: replaces the entity of the same id.
    pub id: String,
    /// Lifetime (zero: until replaced).
    pub lifetime: Duration,
    /// Follows its frame.
    pub frame_locked: bool,
    /// Metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows.
    pub arrows: Vec<ArrowPrimitive>,
    /// Cubes.
    pub cubes: Vec<BoxPrimitive>,
    /// Spheres.
    pub spheres: Vec<BoxPrimitive>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models.
    pub models: Vec<ModelPrimitive>,
}

/// `foxglove_msgs/SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    /// Entities older than this are deleted.
    pub timestamp: Time,
    /// 0 matching id, 1 all.
    pub r#type: u8,
    /// The id.
    pub id: String,
}

/// `foxglove_msgs/SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Deletions (none).
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities added or replaced.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove_msgs/PoseInFrame`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseInFrame {
    /// Stamp (pipeline time).
    pub timestamp: Time,
    /// Frame.
    pub frame_id: String,
    /// Pose.
    pub pose: Pose,
}

const COLOR: &str = "float64 r\nfloat64 g\nfloat64 b\nfloat64 a";
const ENTITY: &str = "builtin_interfaces/Time timestamp\nstring frame_id\nstring id\n\
builtin_interfaces/Duration lifetime\nbool frame_locked\nfoxglove_msgs/KeyValuePair[] metadata\n\
foxglove_msgs/ArrowPrimitive[] arrows\nfoxglove_msgs/CubePrimitive[] cubes\n\
foxglove_msgs/SpherePrimitive[] spheres\nfoxglove_msgs/CylinderPrimitive[] cylinders\n\
foxglove_msgs/LinePrimitive[] lines\nfoxglove_msgs/TriangleListPrimitive[] triangles\n\
foxglove_msgs/TextPrimitive[] texts\nfoxglove_msgs/ModelPrimitive[] models";
const BOX: &str = "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color";

/// Schema name and text of `foxglove_msgs/msg/SceneUpdate`.
pub fn scene_update_schema() -> (&'static str, String) {
    let deps: &[(&str, &str)] = &[
        (
            "foxglove_msgs/SceneEntityDeletion",
            "uint8 MATCHING_ID=0\nuint8 ALL=1\nbuiltin_interfaces/Time timestamp\nuint8 type\nstring id",
        ),
        ("builtin_interfaces/Time", TIME),
        ("foxglove_msgs/SceneEntity", ENTITY),
        ("builtin_interfaces/Duration", TIME),
        ("foxglove_msgs/KeyValuePair", "string key\nstring value"),
        (
            "foxglove_msgs/ArrowPrimitive",
            "geometry_msgs/Pose pose\nfloat64 shaft_length\nfloat64 shaft_diameter\n\
             float64 head_length\nfloat64 head_diameter\nfoxglove_msgs/Color color",
        ),
        ("geometry_msgs/Pose", POSE),
        ("geometry_msgs/Point", POINT),
        ("geometry_msgs/Quaternion", QUATERNION),
        ("foxglove_msgs/Color", COLOR),
        ("foxglove_msgs/CubePrimitive", BOX),
        ("geometry_msgs/Vector3", VECTOR3),
        ("foxglove_msgs/SpherePrimitive", BOX),
        (
            "foxglove_msgs/CylinderPrimitive",
            "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfloat64 bottom_scale\n\
             float64 top_scale\nfoxglove_msgs/Color color",
        ),
        (
            "foxglove_msgs/LinePrimitive",
            "uint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\nuint8 LINE_LIST=2\nuint8 type\n\
             geometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\n\
             geometry_msgs/Point[] points\nfoxglove_msgs/Color color\n\
             foxglove_msgs/Color[] colors\nuint32[] indices",
        ),
        (
            "foxglove_msgs/TriangleListPrimitive",
            "geometry_msgs/Pose pose\ngeometry_msgs/Point[] points\nfoxglove_msgs/Color color\n\
             foxglove_msgs/Color[] colors\nuint32[] indices",
        ),
        (
            "foxglove_msgs/TextPrimitive",
            "geometry_msgs/Pose pose\nbool billboard\nfloat64 font_size\nbool scale_invariant\n\
             foxglove_msgs/Color color\nstring text",
        ),
        (
            "foxglove_msgs/ModelPrimitive",
            "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nfoxglove_msgs/Color color\n\
             bool use_embedded_materials\nstring url\nstring mime_type\nuint8[] data",
        ),
    ];
    (
        SCENE_UPDATE_SCHEMA,
        schema_text(
            "foxglove_msgs/SceneEntityDeletion[] deletions\nfoxglove_msgs/SceneEntity[] entities",
            deps,
        ),
    )
}

/// Schema name and text of `foxglove_msgs/msg/PoseInFrame`.
pub fn pose_in_frame_schema() -> (&'static str, String) {
    (
        POSE_IN_FRAME_SCHEMA,
        schema_text(
            "builtin_interfaces/Time timestamp\nstring frame_id\ngeometry_msgs/Pose pose",
            &[
                ("builtin_interfaces/Time", TIME),
                ("geometry_msgs/Pose", POSE),
                ("geometry_msgs/Point", POINT),
                ("geometry_msgs/Quaternion", QUATERNION),
            ],
        ),
    )
}

fn color(c: Rgba) -> Color {
    let [r, g, b, a] = c.0;
    Color { r, g, b, a }
}

fn point([x, y, z]: [f64; 3]) -> Point {
    Point { x, y, z }
}

fn vector3([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 { x, y, z }
}

/// A pose at `p`, not rotated.
fn at(p: [f64; 3]) -> Pose {
    Pose {
        position: point(p),
        orientation: Quaternion::default(),
    }
}

fn line_type(kind: LineKind) -> u8 {
    match kind {
        LineKind::Strip => 0,
        LineKind::Loop => 1,
    }
}

uwbnav_scene::scene_encoding! {
    stamp: Time => std::convert::identity;
    SceneUpdate { SceneEntity { BoxPrimitive, CylinderPrimitive, LinePrimitive, TextPrimitive } };
    pose: at, size: vector3, color: color, point: point, line_type: line_type,
}

/// Add `/scene` and `/pose`.
pub fn add_channels(w: &mut RecordingWriter) -> Result<(), WriteError> {
    let (name, text) = scene_update_schema();
    w.add_topic(TOPIC_SCENE, name, &text)?;
    let (name, text) = pose_in_frame_schema();
    w.add_topic(TOPIC_POSE, name, &text)?;
    Ok(())
}

/// The recorder's scene: fed every sample, it writes the scene and the pose at each
/// estimate.
#[derive(Debug, Clone)]
pub struct SceneWriter {
    model: SceneModel,
    tag_height: f64,
}

impl SceneWriter {
    /// The scene of a launch file.
    pub fn new(lf: &LaunchFile) -> Self {
        Self {
            model: SceneModel::with_path_step(lf, RECORDING_PATH_LEN, RECORDING_PATH_STEP),
            tag_height: lf.robot.tag_height,
        }
    }

    /// Feed a sample; at an estimate, write `/scene` and `/pose` with the estimate's log
    /// time `log_time_ns` (publish time: its `publish_mono_ns`).
    pub fn observe(
        &mut self,
        w: &mut RecordingWriter,
        s: &AnySample,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        match s {
            AnySample::Range(r) => self.model.on_range(r),
            AnySample::Truth(t) => self.model.on_truth(t),
            AnySample::Estimate(e) => {
                self.model.on_estimate(e);
                let stamp = Time::from_ns(e.header.stamp_ns);
                let t = e.header.publish_mono_ns;
                let update = scene_update(&self.model.entities(), stamp);
                let log = log_time_ns;
                w.write(TOPIC_SCENE, log, t, &encode(TOPIC_SCENE, &update)?)?;
                let pose = PoseInFrame {
                    timestamp: stamp,
                    frame_id: FRAME_MAP.into(),
                    pose: Pose {
                        position: Point {
                            x: e.x,
                            y: e.y,
                            z: self.tag_height,
                        },
                        orientation: Quaternion::from_yaw(e.theta),
                    },
                };
                w.write(TOPIC_POSE, log, t, &encode(TOPIC_POSE, &pose)?)?;
            }
            _ => {}
        }
        Ok(())
    }
}

fn encode<T: Serialize>(topic: &str, m: &T) -> Result<Vec<u8>, WriteError> {
    ros2::encode(m).map_err(|source| WriteError::Encode {
        topic: topic.to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_scene::testing::launch_file;

    #[test]
    fn a_scene_update_round_trips_through_cdr() {
        let model = SceneModel::new(&launch_file(), 10);
        let u = scene_update(&model.entities(), Time::from_ns(1_500_000_000));
        let bytes = ros2::encode(&u).expect("encodes");
        let back: SceneUpdate = ros2::decode(&bytes).expect("decodes");
        assert_eq!(back, u);
        assert_eq!(back.entities[0].id, "anchors");
        assert_eq!(back.entities[0].spheres.len(), 3);
        assert_eq!(back.entities[1].cylinders[0].size.x, 1.0);
    }

    #[test]
    fn the_schema_lists_every_dependency_once() {
        let (name, text) = scene_update_schema();
        assert_eq!(name, "foxglove_msgs/msg/SceneUpdate");
        for dep in [
            "foxglove_msgs/SceneEntity",
            "foxglove_msgs/LinePrimitive",
            "foxglove_msgs/TextPrimitive",
            "geometry_msgs/Point",
            "builtin_interfaces/Duration",
        ] {
            assert_eq!(text.matches(&format!("MSG: {dep}\n")).count(), 1, "{dep}");
        }
    }
}
