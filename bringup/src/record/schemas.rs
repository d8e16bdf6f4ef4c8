//! The JSON Schemas of the recording, one per topic. Where Foxglove has a well-known schema
//! (`foxglove.LaserScan`, `foxglove.PoseInFrame`, `foxglove.Grid`, `foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`) the schema carries that name and its fields, so a viewer draws the
//! topic; our own extra fields sit beside them (a JSON reader ignores what it does not know), so
//! nothing the channel carried is lost. The rest use `robot.*` schemas of our own.

use serde_json::{json, Map, Value};

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "description": description })
}

/// A `CLOCK_MONOTONIC` stamp as our own messages carry it: integer nanoseconds.
fn stamp(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": format!("{description} (CLOCK_MONOTONIC ns)") })
}

fn time(description: &str) -> Value {
    json!({ "type": "object", "title": "time", "description": description, "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } } })
}

fn vector3() -> Value {
    json!({ "title": "foxglove.Vector3", "type": "object",
        "properties": { "x": number("x"), "y": number("y"), "z": number("z") } })
}

fn pose(description: &str) -> Value {
    json!({ "title": "foxglove.Pose", "type": "object", "description": description, "properties": {
        "position": vector3(),
        "orientation": { "title": "foxglove.Quaternion", "type": "object", "properties": {
            "x": number("x"), "y": number("y"), "z": number("z"), "w": number("w") } } } })
}

fn pose2(description: &str) -> Value {
    json!({ "type": "object", "description": description, "properties": {
        "x": number("metres"), "y": number("metres"), "theta": number("radians") } })
}

fn color() -> Value {
    json!({ "title": "foxglove.Color", "type": "object",
        "properties": { "r": number("0…1"), "g": number("0…1"), "b": number("0…1"), "a": number("0…1") } })
}

fn object(title: &str, description: &str, properties: Vec<(&str, Value)>) -> Value {
    let mut props = Map::new();
    for (name, value) in properties {
        props.insert(name.to_string(), value);
    }
    json!({ "title": title, "description": description, "type": "object", "properties": props })
}

fn array(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
}

/// `foxglove.PoseInFrame` plus the channel's own fields.
pub fn pose_in_frame(description: &str, extra: Vec<(&str, Value)>) -> Value {
    let mut props = vec![
        ("timestamp", time("Timestamp of pose")),
        ("frame_id", json!({ "type": "string", "description": "Frame of reference" })),
        ("pose", pose("Pose in 3D space")),
    ];
    props.extend(extra);
    object("foxglove.PoseInFrame", description, props)
}

/// `robot/odometry`.
pub fn odometry() -> Value {
    pose_in_frame("rt-loop's model pose (robot/odometry)", vec![
        ("stamp", stamp("when the model pose was valid")),
        ("pose_in_map", pose2("model pose of base in map")),
        ("v", number("commanded forward speed, m/s")),
        ("omega", number("commanded yaw rate, rad/s")),
        ("seq", integer("rt-loop cycle counter")),
        ("run_state", integer("RunState as u8")),
    ])
}

/// `robot/pose_fix`.
pub fn pose_fix() -> Value {
    pose_in_frame("perception's pose fix (robot/pose_fix)", vec![
        ("scan_stamp", stamp("the scan the pose belongs to")),
        ("scan_received_stamp", stamp("the scan's last byte read")),
        ("publish_stamp", stamp("the fix was published")),
        ("pose_in_map", pose2("pose of base in map at scan_stamp")),
        ("rms_m", number("ICP RMS, metres")),
        ("inlier_ratio", number("0…1")),
        ("seq", integer("increments per fix")),
        ("degenerate", json!({ "type": "boolean" })),
        ("reset", json!({ "type": "boolean", "description": "a global (re)localisation: replaces rt-loop's model pose" })),
    ])
}

/// `sim/truth`.
pub fn truth() -> Value {
    pose_in_frame("the simulator's true pose (sim/truth)", vec![
        ("stamp", stamp("host time of this state")),
        ("pose_in_map", pose2("true pose of base in map")),
        ("v", number("m/s")),
        ("omega", number("rad/s")),
        ("clearance_m", number("metres")),
        ("min_clearance_m", number("metres")),
        ("collisions", integer("contacts since start")),
        ("last_collision_stamp", stamp("last contact began")),
        ("scenario_time_s", number("seconds")),
        ("duty_left", number("0…1")),
        ("duty_right", number("0…1")),
    ])
}

/// `robot/scan` as `foxglove.LaserScan` plus the record's own fields.
pub fn scan() -> Value {
    object("foxglove.LaserScan", "one scan as perception saw and used it (robot/scan)", vec![
        ("timestamp", time("Timestamp of scan")),
        ("frame_id", json!({ "type": "string" })),
        ("pose", pose("Origin of scan relative to frame of reference")),
        ("start_angle", number("Bearing of first point, radians")),
        ("end_angle", number("Bearing of last point, radians")),
        ("ranges", array(json!({ "type": "number" }), "metres; 0 where the sensor sent an error code")),
        ("intensities", array(json!({ "type": "number" }), "empty (the URG sends none)")),
        ("angle_min", number("first beam in the laser frame, radians (as the record has it)")),
        ("angle_increment", number("between beams, radians")),
        ("scan_stamp", stamp("first measured step")),
        ("decoded_stamp", stamp("line complete and decoded")),
        ("publish_stamp", stamp("record published")),
        ("guess_in_map", pose2("ICP initial guess")),
        ("pose_in_map", pose2("ICP result")),
        ("decode_ns", integer("ns")),
        ("filter_ns", integer("ns")),
        ("icp_ns", integer("ns")),
        ("plan_ns", integer("ns")),
        ("seq", integer("driver's scan sequence")),
        ("sensor_ms", integer("the sensor's 24-bit ms clock")),
        ("rms_m", json!({ "type": ["number", "null"], "description": "ICP RMS (null: no match attempted)" })),
        ("localized", json!({ "type": "boolean" })),
        ("range_codes", array(array(json!({ "type": "integer" }), "[beam index, code]"), "the sensor's error codes (< 20 mm values), where `ranges` has 0; the raw ranges in mm are ranges × 1000 with these put back")),
        ("points", integer("filtered points used for matching: the scan's rows in robot/scan_points")),
        ("obstacles", integer("obstacle points: the scan's rows in robot/scan_points with `obstacle`")),
    ])
}

/// `robot/map` as `foxglove.Grid` (the map_server cell values as one signed byte per cell).
pub fn grid() -> Value {
    object("foxglove.Grid", "the map (one message at the start)", vec![
        ("timestamp", time("Timestamp of grid")),
        ("frame_id", json!({ "type": "string" })),
        ("pose", pose("Origin of grid's corner relative to frame of reference")),
        ("column_count", json!({ "type": "integer", "minimum": 0 })),
        ("cell_size", json!({ "title": "foxglove.Vector2", "type": "object", "properties": { "x": number("m"), "y": number("m") } })),
        ("row_stride", json!({ "type": "integer", "minimum": 0 })),
        ("cell_stride", json!({ "type": "integer", "minimum": 0 })),
        ("fields", array(json!({ "title": "foxglove.PackedElementField", "type": "object", "properties": {
            "name": { "type": "string" }, "offset": { "type": "integer", "minimum": 0 },
            "type": { "title": "foxglove.NumericType", "type": "integer" } } }), "Fields in data")),
        ("data", json!({ "type": "string", "contentEncoding": "base64" })),
    ])
}

/// `robot/path` as `foxglove.SceneUpdate` with one line strip, plus the plan's own fields.
pub fn path() -> Value {
    let line = object("foxglove.LinePrimitive", "the path", vec![
        ("type", json!({ "title": "foxglove.LineType", "type": "integer", "description": "0 LINE_STRIP" })),
        ("pose", pose("origin of the points")),
        ("thickness", number("metres")),
        ("scale_invariant", json!({ "type": "boolean" })),
        ("points", array(vector3(), "path points")),
        ("color", color()),
        ("colors", array(color(), "empty")),
        ("indices", array(json!({ "type": "integer" }), "empty")),
    ]);
    let empty = |what: &str| array(json!({ "type": "object" }), &format!("{what} (unused)"));
    let entity = object("foxglove.SceneEntity", "the plan", vec![
        ("timestamp", time("Timestamp of the entity")),
        ("frame_id", json!({ "type": "string" })),
        ("id", json!({ "type": "string" })),
        ("lifetime", json!({ "type": "object", "title": "duration", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } })),
        ("frame_locked", json!({ "type": "boolean" })),
        ("metadata", array(json!({ "title": "foxglove.KeyValuePair", "type": "object", "properties": { "key": { "type": "string" }, "value": { "type": "string" } } }), "plan fields")),
        ("arrows", empty("arrows")), ("cubes", empty("cubes")), ("spheres", empty("spheres")),
        ("cylinders", empty("cylinders")), ("triangles", empty("triangles")),
        ("texts", empty("texts")), ("models", empty("models")),
        ("lines", array(line, "the path as one line strip")),
    ]);
    object("foxglove.SceneUpdate", "a plan (robot/path)", vec![
        ("deletions", array(json!({ "type": "object" }), "none")),
        ("entities", array(entity, "one entity, id `path`")),
        ("plan_id", integer("increments per plan")),
        ("stamp", stamp("plan made")),
        ("goal", pose2("goal in map")),
        ("theta_begin", number("radians")),
        ("theta_end", number("radians")),
        ("timed_points", array(array(json!({ "type": "number" }), "[x m, y m, t s]"), "the timed path")),
    ])
}

/// `tf`: `foxglove.FrameTransform` (map → base from odometry, base → laser from robot.toml).
pub fn frame_transform() -> Value {
    object("foxglove.FrameTransform", "a transform between two frames", vec![
        ("timestamp", time("Timestamp of transform")),
        ("parent_frame_id", json!({ "type": "string" })),
        ("child_frame_id", json!({ "type": "string" })),
        ("translation", vector3()),
        ("rotation", json!({ "title": "foxglove.Quaternion", "type": "object", "properties": {
            "x": number("x"), "y": number("y"), "z": number("z"), "w": number("w") } })),
    ])
}

/// `robot/timing`: one message per batch of cycle records (the trace report's input).
pub fn timing() -> Value {
    let record = object("robot.CycleRecord", "what one rt-loop cycle saw of time", vec![
        ("deadline", stamp("the absolute deadline slept until")),
        ("wake", stamp("woke")),
        ("compute_end", stamp("read → update → write finished")),
        ("pose_fix_scan_stamp", stamp("scan stamp of the newest pose fix known (0: none)")),
        ("pose_fix_publish_stamp", stamp("publish stamp of that fix")),
        ("safety_scan_stamp", stamp("scan stamp of the newest safety heartbeat")),
        ("cycle", integer("cycle counter")),
        ("applied_pose_fix_seq", integer("pose fix applied in this cycle (0: none)")),
    ]);
    object("robot.TimingBatch", "rt-loop's per-cycle records, oldest first (robot/timing)", vec![
        ("records", array(record, "the batch's valid records")),
    ])
}

/// `robot/safety`.
pub fn safety() -> Value {
    object("robot.Safety", "too-close verdict and perception heartbeat (robot/safety)", vec![
        ("scan_stamp", stamp("the scan")), ("publish_stamp", stamp("published")),
        ("nearest_m", number("smallest margin, metres")), ("beams_inside", integer("beams")),
        ("flags", integer("safety::flags bits")), ("seq", integer("per scan")),
        ("too_close", json!({ "type": "boolean" })),
    ])
}

/// `robot/command`.
pub fn command() -> Value {
    object("robot.Command", "an operator command (robot/command)", vec![
        ("stamp", stamp("sent")), ("pose_in_map", pose2("goal or initial pose")),
        ("seq", integer("per sender")), ("kind", integer("CommandKind as u32")),
    ])
}

/// `robot/status`.
pub fn status() -> Value {
    let c = |d: &str| integer(d);
    object("robot.Status", "rt-loop's state and counters (robot/status)", vec![
        ("stamp", stamp("written")), ("goal", pose2("goal in force")), ("pose_in_map", pose2("model pose")),
        ("duty_left", number("0…1")), ("duty_right", number("0…1")), ("cycles", c("cycles run")),
        ("overruns", c("missed deadlines")), ("rejected_inputs", c("inputs rejected")),
        ("pose_fixes_applied", c("fixes applied")), ("plan_id", c("plan followed")),
        ("path_index", c("nearest path point")), ("run_state", c("RunState as u8")),
        ("has_goal", json!({ "type": "boolean" })), ("reason", c("status::reason")), ("stops", c("times blocked")),
    ])
}

/// `sim/motor`.
pub fn motor() -> Value {
    object("robot.MotorDuties", "PWM duties as on the pins (sim/motor)", vec![
        ("stamp", stamp("written")), ("duty_left", number("0…1, 0.5 neutral")),
        ("duty_right", number("0…1, 0.5 neutral")), ("seq", integer("writer's cycle")),
    ])
}

/// `sim/encoder`.
pub fn encoder() -> Value {
    object("robot.EncoderCounts", "cumulative encoder pulses (sim/encoder)", vec![
        ("stamp", stamp("read")), ("left_pulses", integer("pulses")), ("right_pulses", integer("pulses")),
    ])
}

/// `robot/timing_summary` (live and recorded): one batch of rt-loop cycles in a few plottable figures.
pub fn timing_summary() -> Value {
    object("robot.TimingSummary", "figures of one robot/timing batch, for plots", vec![
        ("stamp", stamp("the batch's last cycle finished")), ("cycles", integer("records in the batch")),
        ("last_cycle", integer("cycle counter of the last record")),
        ("wake_latency_max_us", number("largest wake − deadline, µs")),
        ("wake_latency_mean_us", number("mean wake − deadline, µs")),
        ("compute_max_us", number("largest compute_end − wake, µs")),
        ("pose_fix_age_ms", json!({ "type": ["number", "null"], "description": "last cycle − newest fix's scan stamp, ms (thesis §8 dead time)" })),
        ("long_steps", integer("cycles of the batch that stepped by measured time after skipped deadlines")),
    ])
}
