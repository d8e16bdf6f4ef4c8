//! Poses published by a Foxglove client, turned into operator commands.
//!
//! What Foxglove's 3D panel sends (its publish tool, read from the app's source: the 3D panel's
//! `publish.ts` and the WebSocket player's `setPublishers`/`publish`): it advertises the goal topic
//! (default `/move_base_simple/goal`) with schema name `geometry_msgs/PoseStamped` and the
//! pose-estimate topic (default `/initialpose`) with `geometry_msgs/PoseWithCovarianceStamped`, in
//! the first of the server's `supportedEncodings` it can write (`json`, `ros1`, `cdr`); a server
//! that is not ROS (ours) offers only `json`, so each click arrives as the UTF-8 JSON of
//! `{"header":{"stamp":{"sec","nsec"},"frame_id"},"pose":{"position":{x,y,z},"orientation":{x,y,z,w}}}`
//! or, for the estimate, `{"header":…,"pose":{"covariance":[36],"pose":{…}}}`. The frame is the
//! panel's display frame. The panel only offers its publish tool when the server's info names a
//! `ROS_DISTRO` (its "ros1"/"ros2" data-source profile), which is why the server sets one.
//! A `foxglove.PoseInFrame` in JSON (`{"frame_id","pose":{…}}`) is accepted too.
//!
//! Every pose is checked as any command is: finite, in the `map` frame, inside the map and on a
//! free cell (the planner's occupied threshold), before it becomes a command. What is refused is
//! said to the client (a status message) and logged, and nothing is sent.

use serde_json::Value;
use shared_types::channels::CommandKind;
use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

/// From this cell value up the planner treats a cell as occupied (`perception` planner).
const OCCUPIED_FROM: i8 = 50;

/// Which command a client topic stands for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicRoles {
    /// Topics whose poses become `SetGoal`.
    pub goal_topics: Vec<String>,
    /// Topics whose poses become `SetInitialPose`.
    pub pose_topics: Vec<String>,
}

impl TopicRoles {
    /// The command kind of `topic`, if it is one we accept.
    pub fn kind_of(&self, topic: &str) -> Option<CommandKind> {
        if self.goal_topics.iter().any(|t| t == topic) {
            Some(CommandKind::SetGoal)
        } else if self.pose_topics.iter().any(|t| t == topic) {
            Some(CommandKind::SetInitialPose)
        } else {
            None
        }
    }
}

/// The planar pose in a published message, in `map`; an error says what is wrong with it.
pub fn parse_pose(payload: &[u8]) -> Result<Pose2, String> {
    let value: Value = serde_json::from_slice(payload).map_err(|e| format!("not JSON: {e}"))?;
    let frame = value
        .pointer("/header/frame_id")
        .or_else(|| value.get("frame_id"))
        .and_then(Value::as_str)
        .ok_or("no header.frame_id (or frame_id)")?;
    // The map's frame; a leading slash is ROS 1 style for the same name.
    if frame.trim_start_matches('/') != "map" {
        return Err(format!("pose is in frame `{frame}`; set the 3D panel's display frame to `map`"));
    }
    // PoseWithCovarianceStamped nests the pose once more than PoseStamped.
    let pose = match value.pointer("/pose/pose") {
        Some(inner) if inner.get("position").is_some() => inner,
        _ => value.get("pose").ok_or("no pose")?,
    };
    let number = |path: &str| -> Result<f64, String> {
        let v = pose.pointer(path).and_then(Value::as_f64).ok_or_else(|| format!("pose{path} missing or not a number"))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("pose{path} is not finite"))
        }
    };
    let (x, y) = (number("/position/x")?, number("/position/y")?);
    let (qx, qy, qz, qw) = (number("/orientation/x")?, number("/orientation/y")?, number("/orientation/z")?, number("/orientation/w")?);
    let norm = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
    // The components are finite, so the norm is too.
    if norm <= 1e-6 {
        return Err("orientation is not a rotation (zero quaternion)".into());
    }
    // Yaw of the rotation (REP 103: about z, counter-clockwise); a planar tool sends x = y = 0.
    let theta = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
    Ok(Pose2::new(x, y, theta))
}

/// Refuses a pose outside the map or on a cell that is not known to be free.
pub fn check_in_map(pose: Pose2, grid: &OccupancyGrid) -> Result<(), String> {
    if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
        return Err("pose is not finite".into());
    }
    if !grid.contains(pose.x, pose.y) {
        let (w, h) = grid.size_m();
        return Err(format!(
            "({:.3}, {:.3}) is outside the map (x {:.3} … {:.3}, y {:.3} … {:.3})",
            pose.x,
            pose.y,
            grid.origin.x,
            grid.origin.x + w,
            grid.origin.y,
            grid.origin.y + h
        ));
    }
    let (ix, iy) = grid.cell_of(pose.x, pose.y);
    match grid.get(ix, iy) {
        Some(value) if (0..OCCUPIED_FROM).contains(&value) => Ok(()),
        Some(value) if value < 0 => Err(format!("({:.3}, {:.3}) is on an unknown cell of the map", pose.x, pose.y)),
        _ => Err(format!("({:.3}, {:.3}) is on an occupied cell of the map", pose.x, pose.y)),
    }
}

/// A published message → the command it asks for, or why it is refused.
pub fn to_command(roles: &TopicRoles, topic: &str, payload: &[u8], grid: Option<&OccupancyGrid>) -> Result<(CommandKind, Pose2), String> {
    let kind = roles.kind_of(topic).ok_or_else(|| format!("topic `{topic}` is not a goal or pose topic of this server"))?;
    let pose = parse_pose(payload)?;
    let grid = grid.ok_or("the server has no map to check poses against (start it with a config or --map)")?;
    check_in_map(pose, grid)?;
    Ok((kind, pose))
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::map::{FREE, OCCUPIED};

    fn grid() -> OccupancyGrid {
        // 2 m × 2 m at 0.1 m, origin (-1, -1); one occupied cell around (0.55, 0.55).
        let mut grid = OccupancyGrid::filled(20, 20, 0.1, Pose2::new(-1.0, -1.0, 0.0), FREE);
        grid.set(15, 15, OCCUPIED);
        grid.set(2, 2, -1);
        grid
    }

    fn roles() -> TopicRoles {
        TopicRoles { goal_topics: vec!["/move_base_simple/goal".into(), "/goal_pose".into()], pose_topics: vec!["/initialpose".into()] }
    }

    fn pose_stamped(frame: &str, x: f64, y: f64, yaw: f64) -> Vec<u8> {
        let (s, c) = (yaw * 0.5).sin_cos();
        format!(
            r#"{{"header":{{"stamp":{{"sec":1,"nsec":2}},"frame_id":"{frame}"}},"pose":{{"position":{{"x":{x},"y":{y},"z":0}},"orientation":{{"x":0,"y":0,"z":{s},"w":{c}}}}}}}"#
        )
        .into_bytes()
    }

    #[test]
    fn a_goal_from_the_3d_panel_becomes_set_goal() {
        let (kind, pose) = to_command(&roles(), "/move_base_simple/goal", &pose_stamped("map", 0.25, -0.5, 1.0), Some(&grid())).unwrap();
        assert_eq!(kind, CommandKind::SetGoal);
        assert!((pose.x - 0.25).abs() < 1e-12 && (pose.y + 0.5).abs() < 1e-12 && (pose.theta - 1.0).abs() < 1e-9, "{pose:?}");
    }

    #[test]
    fn a_pose_estimate_with_covariance_becomes_set_initial_pose() {
        let (s, c) = (-0.5f64).sin_cos();
        let msg = format!(
            r#"{{"header":{{"stamp":{{"sec":1,"nsec":2}},"frame_id":"map"}},"pose":{{"covariance":[0.25,0,0,0,0,0,0,0.25,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0.07],"pose":{{"position":{{"x":-0.5,"y":0.5,"z":0}},"orientation":{{"x":0,"y":0,"z":{s},"w":{c}}}}}}}}}"#
        );
        let (kind, pose) = to_command(&roles(), "/initialpose", msg.as_bytes(), Some(&grid())).unwrap();
        assert_eq!(kind, CommandKind::SetInitialPose);
        assert!((pose.theta + 1.0).abs() < 1e-9, "{pose:?}");
    }

    #[test]
    fn bad_poses_are_refused_with_the_reason() {
        let g = grid();
        let refuse = |topic: &str, msg: &[u8]| to_command(&roles(), topic, msg, Some(&g)).unwrap_err();
        assert!(refuse("/goal_pose", &pose_stamped("map", 5.0, 0.0, 0.0)).contains("outside the map"));
        assert!(refuse("/goal_pose", &pose_stamped("map", 0.55, 0.55, 0.0)).contains("occupied"));
        assert!(refuse("/goal_pose", &pose_stamped("map", -0.75, -0.75, 0.0)).contains("unknown"));
        assert!(refuse("/goal_pose", &pose_stamped("base", 0.0, 0.0, 0.0)).contains("frame `base`"));
        assert!(refuse("/clicked_point", &pose_stamped("map", 0.0, 0.0, 0.0)).contains("not a goal"));
        assert!(refuse("/goal_pose", b"{not json").contains("not JSON"));
        assert!(refuse("/goal_pose", br#"{"header":{"frame_id":"map"},"pose":{"position":{"x":"a","y":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#).contains("position/x"));
        assert!(refuse("/goal_pose", br#"{"header":{"frame_id":"map"},"pose":{"position":{"x":0,"y":0},"orientation":{"x":0,"y":0,"z":0,"w":0}}}"#).contains("quaternion"));
        assert!(to_command(&roles(), "/goal_pose", &pose_stamped("map", 0.0, 0.0, 0.0), None).unwrap_err().contains("no map"));
    }

    #[test]
    fn a_foxglove_pose_in_frame_is_accepted_too() {
        let msg = br#"{"timestamp":{"sec":0,"nsec":0},"frame_id":"/map","pose":{"position":{"x":0.1,"y":0.2,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#;
        let (_, pose) = to_command(&roles(), "/goal_pose", msg, Some(&grid())).unwrap();
        assert_eq!((pose.x, pose.y, pose.theta), (0.1, 0.2, 0.0));
    }
}
