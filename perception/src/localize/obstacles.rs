//! Unknown objects, thesis §6 steps 5 and 7. Before matching, a point is an unknown object when it
//! is farther than d1 from the previous filtered scan AND farther than d2 from the map: what the
//! robot saw a moment ago is kept even if the map lacks it, so a small pose error cannot eat the
//! room. After matching, points farther than the extraction distance from the map are the
//! obstacle points the planner avoids.

use shared_types::config::perception::Obstacles;
use shared_types::Pose2;

use super::Cloud;

/// The points (in `base`) that are not unknown objects when placed in `map` by `map_from_base`.
/// `previous_in_map` is the previous filtered scan; without one (the first scan, which the thesis
/// requires to be taken in an undisturbed room) only the map distance decides.
pub fn unknown_object_filter(
    points: &[[f64; 2]],
    map_from_base: &Pose2,
    previous_in_map: Option<&Cloud>,
    map: &Cloud,
    params: &Obstacles,
) -> Vec<[f64; 2]> {
    let d1_2 = params.scan_distance_m * params.scan_distance_m;
    points
        .iter()
        .copied()
        .filter(|p| {
            let (x, y) = map_from_base.transform_point(p[0], p[1]);
            // The previous scan is asked only about points the map does not explain.
            let far_from_map = map.closest_within([x, y], params.map_distance_m).is_none();
            !(far_from_map && previous_in_map.is_none_or(|prev| prev.nearest([x, y]).1 > d1_2))
        })
        .collect()
}

/// The second pass (§6.7): points (in `base`) placed by the matched `map_from_base` that lie
/// farther than `distance` from the map, returned in `map`.
pub fn extract_obstacles(points: &[[f64; 2]], map_from_base: &Pose2, map: &Cloud, distance: f64) -> Vec<[f64; 2]> {
    points
        .iter()
        .map(|p| {
            let (x, y) = map_from_base.transform_point(p[0], p[1]);
            [x, y]
        })
        .filter(|&q| map.closest_within(q, distance).is_none())
        .collect()
}
