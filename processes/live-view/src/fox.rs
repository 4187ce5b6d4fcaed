//! The thin shell between the scene and the Foxglove SDK: plain primitives in, Foxglove's
//! well-known protobuf messages out (`foxglove.SceneUpdate`, `foxglove.PoseInFrame`,
//! `foxglove.FrameTransforms`, `foxglove.Grid`), and the SDK channels they are logged on.
//!
//! Nothing here decides what is drawn: [`uwbnav_scene`] did. Timestamps are the wall clock
//! at publication (what Foxglove's live timeline runs on); the pipeline time is in the JSON
//! channels.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::bytes::Bytes;
use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, Grid, LinePrimitive,
    PackedElementField, Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector2, Vector3, line_primitive,
    packed_element_field,
};
use foxglove::{Channel, Context, RawChannel, Schema};
use serde_json::Value;
use uwbnav_scene::{FRAME_BASE, FRAME_MAP, LineKind, PoseView, Rgba, yaw_quaternion};

use crate::field::FieldGrid;

/// The topics the live view serves.
pub mod topics {
    /// `foxglove.SceneUpdate`: anchors, ranges, estimate and ellipses, truth, paths, goal.
    pub const SCENE: &str = "/scene";
    /// `foxglove.PoseInFrame`: the estimate.
    pub const POSE: &str = "/pose";
    /// `foxglove.PoseInFrame`: the simulated truth.
    pub const TRUTH: &str = "/truth";
    /// `foxglove.FrameTransforms`: `map` → `base_link` at the estimate.
    pub const TF: &str = "/tf";
    /// `foxglove.Grid`: the planner's uncertainty field Ṽ around the robot.
    pub const FIELD: &str = "/uncertainty_field";
    /// JSON: the pipeline's health and the live view's drops.
    pub const HEALTH: &str = "/health";
    /// JSON: each estimate with its standard deviations.
    pub const ESTIMATE: &str = "/estimate";
    /// JSON: each command's latency.
    pub const LATENCY: &str = "/latency";
    /// JSON: each planner command as the pipeline published it.
    pub const COMMAND: &str = "/planner/command";
}

fn color(c: Rgba) -> Option<Color> {
    let [r, g, b, a] = c.0;
    Some(Color { r, g, b, a })
}

fn point([x, y, z]: [f64; 3]) -> Point3 {
    Point3 { x, y, z }
}

fn vector3([x, y, z]: [f64; 3]) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

fn pose_at(p: [f64; 3], yaw: f64) -> Option<Pose> {
    let [qx, qy, qz, qw] = yaw_quaternion(yaw);
    Some(Pose {
        position: vector3(p),
        orientation: Some(Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w: qw,
        }),
    })
}

/// A pose at `p`, not rotated.
fn at(p: [f64; 3]) -> Option<Pose> {
    pose_at(p, 0.0)
}

fn line_type(kind: LineKind) -> i32 {
    match kind {
        LineKind::Strip => line_primitive::Type::LineStrip as i32,
        LineKind::Loop => line_primitive::Type::LineLoop as i32,
    }
}

uwbnav_scene::scene_encoding! {
    stamp: Timestamp => Some;
    SceneUpdate { SceneEntity { SpherePrimitive, CylinderPrimitive, LinePrimitive, TextPrimitive } };
    pose: at, size: vector3, color: color, point: point, line_type: line_type,
}

/// A pose in `map`.
pub fn pose_in_frame(p: &PoseView, z: f64, now: Timestamp) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(now),
        frame_id: FRAME_MAP.into(),
        pose: pose_at([p.x, p.y, z], p.theta),
    }
}

/// The transform `map` → `base_link` at the pose.
pub fn base_link(p: &PoseView, z: f64, now: Timestamp) -> FrameTransforms {
    let [qx, qy, qz, qw] = yaw_quaternion(p.theta);
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(now),
            parent_frame_id: FRAME_MAP.into(),
            child_frame_id: FRAME_BASE.into(),
            translation: Some(Vector3 { x: p.x, y: p.y, z }),
            rotation: Some(Quaternion {
                x: qx,
                y: qy,
                z: qz,
                w: qw,
            }),
        }],
    }
}

/// The field as a `foxglove.Grid` in `map`: two float32 fields per cell, `v_tilde` and
/// `log10_v_tilde`.
pub fn grid(g: &FieldGrid, now: Timestamp) -> Grid {
    let mut data = Vec::with_capacity(g.values.len() * 8);
    for (v, l) in g.values.iter().zip(&g.log10) {
        data.extend_from_slice(&v.to_le_bytes());
        data.extend_from_slice(&l.to_le_bytes());
    }
    let field = |name: &str, offset: u32| PackedElementField {
        name: name.into(),
        offset,
        r#type: packed_element_field::NumericType::Float32 as i32,
    };
    Grid {
        timestamp: Some(now),
        frame_id: FRAME_MAP.into(),
        pose: pose_at([g.origin[0], g.origin[1], 0.0], 0.0),
        column_count: g.columns,
        cell_size: Some(Vector2 {
            x: g.cell,
            y: g.cell,
        }),
        row_stride: g.columns * 8,
        cell_stride: 8,
        fields: vec![field("v_tilde", 0), field("log10_v_tilde", 4)],
        data: Bytes::from(data),
    }
}

/// A channel the SDK would not create.
#[derive(Debug, thiserror::Error)]
#[error("cannot create the channel {topic}: {reason}")]
pub struct ChannelError {
    /// The channel's topic.
    pub topic: &'static str,
    /// The SDK's reason.
    pub reason: foxglove::FoxgloveError,
}

/// The SDK's channels of the live view, on one context.
pub struct Channels {
    /// `/scene`.
    pub scene: Channel<SceneUpdate>,
    /// `/pose`.
    pub pose: Channel<PoseInFrame>,
    /// `/truth`.
    pub truth: Channel<PoseInFrame>,
    /// `/tf`.
    pub tf: Channel<FrameTransforms>,
    /// `/uncertainty_field`.
    pub field: Channel<Grid>,
    /// JSON channels by topic.
    pub json: BTreeMap<&'static str, Arc<RawChannel>>,
}

impl Channels {
    /// Create every channel on `ctx` (`simulated`: with `/truth`; on a robot there is none).
    pub fn new(ctx: &Arc<Context>, simulated: bool) -> Result<Self, ChannelError> {
        let mut json = BTreeMap::new();
        for (topic, name) in [
            (topics::HEALTH, "uwbnav.Health"),
            (topics::ESTIMATE, "uwbnav.Estimate"),
            (topics::LATENCY, "uwbnav.Latency"),
            (topics::COMMAND, "uwbnav.PlannerCommand"),
        ] {
            let schema = Schema::new(name, "jsonschema", br#"{"type":"object"}"#.to_vec());
            let ch = ctx
                .channel_builder(topic)
                .message_encoding("json")
                .schema(schema)
                .build_raw()
                .map_err(|reason| ChannelError { topic, reason })?;
            json.insert(topic, ch);
        }
        let truth = ctx.channel_builder(topics::TRUTH).build();
        if !simulated {
            truth.close();
        }
        Ok(Self {
            scene: ctx.channel_builder(topics::SCENE).build(),
            pose: ctx.channel_builder(topics::POSE).build(),
            truth,
            tf: ctx.channel_builder(topics::TF).build(),
            field: ctx.channel_builder(topics::FIELD).build(),
            json,
        })
    }

    /// Log a JSON document on `topic`.
    pub fn log_json(&self, topic: &str, v: &Value) {
        if let Some(ch) = self.json.get(topic)
            && let Ok(bytes) = serde_json::to_vec(v)
        {
            ch.log(&bytes);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_scene::{Entity, Line, Sphere, colours};

    #[test]
    fn entities_encode_as_scene_updates_that_decode_back() {
        let e = Entity {
            id: "x".into(),
            spheres: vec![Sphere {
                center: [1.0, 2.0, 3.0],
                diameter: 0.3,
                color: colours::ANCHOR,
            }],
            lines: vec![Line {
                kind: LineKind::Loop,
                points: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                thickness: 0.02,
                color: colours::RANGE,
            }],
            ..Entity::default()
        };
        let u = scene_update(&[e], Timestamp::new(5, 0));
        let mut buf = Vec::new();
        prost::Message::encode(&u, &mut buf).expect("encodes");
        let back: SceneUpdate = prost::Message::decode(buf.as_slice()).expect("decodes");
        assert_eq!(back.entities[0].id, "x");
        assert_eq!(back.entities[0].frame_id, "map");
        assert_eq!(back.entities[0].lines[0].points.len(), 3);
        assert_eq!(
            back.entities[0].lines[0].r#type,
            line_primitive::Type::LineLoop as i32
        );
        let schema = <SceneUpdate as foxglove::Encode>::get_schema().expect("a schema");
        assert_eq!(schema.name, "foxglove.SceneUpdate");
    }

    #[test]
    fn the_grid_holds_two_floats_per_cell() {
        let g = FieldGrid {
            origin: [1.0, 2.0],
            cell: 0.5,
            columns: 2,
            rows: 2,
            values: vec![1.0, 2.0, 3.0, 4.0],
            log10: vec![0.0, 0.3, 0.47, 0.6],
        };
        let m = grid(&g, Timestamp::new(0, 0));
        assert_eq!(m.data.len(), 4 * 8);
        assert_eq!(m.row_stride, 16);
        assert_eq!(&m.data[8..12], &2.0f32.to_le_bytes());
    }
}
