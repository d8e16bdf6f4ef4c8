// A Foxglove WebSocket client that is not ours: Foxglove's own @foxglove/ws-protocol
// FoxgloveClient, as the Foxglove app uses it. Run by bringup/tests/foxglove_live.rs:
//
//   node client.js ws://127.0.0.1:PORT GOAL_X GOAL_Y GOAL_THETA
//
// It subscribes to the scan, odometry, truth and map, waits until it has a scan and poses,
// then publishes a goal the way Foxglove's 3D panel does (a JSON geometry_msgs/PoseStamped on
// /move_base_simple/goal) and one outside the map, and prints one JSON line of what it saw.
// Exit 0 once the server said the goal was sent and the bad one refused; 1 on timeout or error.
"use strict";

const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, gx, gy, gtheta] = process.argv.slice(2);
const goal = { x: Number(gx), y: Number(gy), theta: Number(gtheta) };
const TIMEOUT_MS = 60000;
const WANTED = ["robot/scan", "robot/odometry_pose", "robot/pose_fix", "sim/truth_pose", "robot/map", "tf"];

const seen = {
  protocol: undefined,
  capabilities: [],
  supported_encodings: [],
  ros_distro: undefined,
  topics: {},
  scan: undefined,
  odometry: undefined,
  pose_fix: undefined,
  truth: undefined,
  truth_at_fix: undefined,
  map: undefined,
  statuses: [],
  goal_sent: false,
  bad_goal_refused: false,
};

function finish(code, error) {
  if (error) seen.error = String(error);
  process.stdout.write(JSON.stringify(seen) + "\n");
  process.exit(code);
}

setTimeout(() => finish(1, "timeout: " + missing().join(", ")), TIMEOUT_MS);

function missing() {
  const m = [];
  if (!seen.scan) m.push("scan");
  if (!seen.odometry) m.push("odometry after the first fix");
  if (!seen.pose_fix) m.push("pose fix");
  if (!seen.truth) m.push("truth");
  if (!seen.map) m.push("map");
  if (!seen.goal_sent) m.push("goal sent");
  if (!seen.bad_goal_refused) m.push("bad goal refused");
  return m;
}

// The SDK's server (0.30) speaks the protocol as `foxglove.sdk.v1` (the same messages as
// ws-protocol's `foxglove.websocket.v1`); Foxglove's app offers both, and so do we.
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // subscription id → channel
const decoder = new TextDecoder();
let published = false;
const truths = []; // the last 10 s of sim/truth_pose (20 Hz), to find the truth at a fix's scan stamp

client.on("error", (e) => finish(1, e && e.message ? e.message : e));
client.on("close", () => finish(1, "connection closed"));
client.on("open", () => {
  seen.protocol = ws.protocol;
});
client.on("serverInfo", (info) => {
  seen.capabilities = info.capabilities;
  seen.supported_encodings = info.supportedEncodings || [];
  seen.ros_distro = info.metadata ? info.metadata.ROS_DISTRO : undefined;
});
client.on("status", (s) => {
  seen.statuses.push({ level: s.level, message: s.message });
  if (/SetGoal .* sent/.test(s.message)) seen.goal_sent = true;
  if (/refused: .*outside the map/.test(s.message)) seen.bad_goal_refused = true;
  if (missing().length === 0) finish(0);
});
client.on("advertise", (list) => {
  for (const channel of list) {
    seen.topics[channel.topic] = { encoding: channel.encoding, schemaName: channel.schemaName };
    if (WANTED.includes(channel.topic)) {
      channels.set(client.subscribe(channel.id), channel);
    }
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const channel = channels.get(subscriptionId);
  if (!channel || channel.encoding !== "json") return;
  const msg = JSON.parse(decoder.decode(data));
  switch (channel.topic) {
    case "robot/scan":
      seen.scan = { ranges: msg.ranges.length, frame_id: msg.frame_id, start_angle: msg.start_angle, end_angle: msg.end_angle, log_time: String(timestamp) };
      break;
    case "robot/odometry_pose":
      // Only once perception has localised: before the operator's pose rt-loop's model is at 0.
      if (seen.pose_fix) seen.odometry = { x: msg.pose.position.x, y: msg.pose.position.y, frame_id: msg.frame_id, stamp: msg.stamp, truth: nearestTruth(msg.stamp) };
      break;
    case "robot/pose_fix":
      if (!seen.pose_fix) seen.pose_fix = { x: msg.pose.position.x, y: msg.pose.position.y, frame_id: msg.frame_id, scan_stamp: msg.scan_stamp };
      break;
    case "sim/truth_pose":
      seen.truth = { x: msg.pose.position.x, y: msg.pose.position.y, stamp: msg.stamp };
      truths.push(seen.truth);
      if (truths.length > 200) truths.shift();
      break;
    case "robot/map":
      seen.map = { column_count: msg.column_count, frame_id: msg.frame_id };
      break;
  }
  if (seen.pose_fix && !seen.truth_at_fix) seen.truth_at_fix = nearestTruth(seen.pose_fix.scan_stamp);
  if (!published && seen.scan && seen.pose_fix && seen.truth_at_fix && seen.odometry && seen.odometry.truth && seen.map) {
    published = true;
    publish();
  }
});

// The truth sample nearest in stamp (CLOCK_MONOTONIC ns, as both messages carry it), if within
// 30 ms (the view topic comes every 50 ms: ≤ 7 mm of travel at the fast run's 0.225 m/s).
function nearestTruth(stamp) {
  let best;
  for (const t of truths) {
    if (!best || Math.abs(t.stamp - stamp) < Math.abs(best.stamp - stamp)) best = t;
  }
  return best && Math.abs(best.stamp - stamp) <= 30e6 ? best : undefined;
}

// What Foxglove's 3D panel sends for "publish pose" against a non-ROS server (json encoding).
function poseStamped(x, y, theta) {
  const now = Date.now();
  return {
    header: { stamp: { sec: Math.floor(now / 1000), nsec: (now % 1000) * 1e6 }, frame_id: "map" },
    pose: { position: { x, y, z: 0 }, orientation: { x: 0, y: 0, z: Math.sin(theta / 2), w: Math.cos(theta / 2) } },
  };
}

function publish() {
  const id = client.advertise({ topic: "/move_base_simple/goal", encoding: "json", schemaName: "geometry_msgs/PoseStamped" });
  const send = (m) => client.sendMessage(id, new TextEncoder().encode(JSON.stringify(m)));
  send(poseStamped(1.0e6, 0, 0)); // outside any map: must be refused
  send(poseStamped(goal.x, goal.y, goal.theta));
}
