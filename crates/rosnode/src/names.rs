//! Topic and frame names, with ROS's command-line remapping (`from:=to`, `__name:=`,
//! `__master:=`; ROS wiki, "Remapping Arguments").

/// The topics of `foresee ros node`, by default the original system's names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// In: the lidar (`sensor_msgs/PointCloud2`).
    pub points: String,
    /// In: tf (odom → base_link); out: map → odom.
    pub tf: String,
    /// In, with `--odom-topic`: `nav_msgs/Odometry`.
    pub odom: String,
    /// Out: the subsampled frame aligned on the map.
    pub sub_points: String,
    /// Out: the risk of the next seconds (`vox_msgs/VoxGrid`).
    pub costmap: String,
    /// Out: the aligned frame with a `classif` field.
    pub classified: String,
    /// Out: the dynamic risk over the horizon, for rviz.
    pub dynamic_visu: String,
    /// Out: the static risk, for rviz.
    pub static_visu: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            points: "/velodyne_points".into(),
            tf: "/tf".into(),
            odom: "/odom".into(),
            sub_points: "/sub_points".into(),
            costmap: "/plan_costmap_3D".into(),
            classified: "/classified_points".into(),
            dynamic_visu: "/dynamic_visu".into(),
            static_visu: "/static_visu".into(),
        }
    }
}

/// A remapping argument that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// `from:=to` with an empty side.
    #[error("remapping '{0}': both sides of ':=' must be names")]
    Malformed(String),
    /// A remapping of a name this node does not use.
    #[error("remapping '{from}': the node has no topic '{from}' (its topics: {known})")]
    Unknown {
        /// The name given.
        from: String,
        /// The node's topics.
        known: String,
    },
}

/// The ROS arguments found among a command line's.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosArgs {
    /// `from:=to` pairs.
    pub remaps: Vec<(String, String)>,
    /// `__name:=`.
    pub name: Option<String>,
    /// `__master:=`.
    pub master: Option<String>,
}

/// Splits `args` into ROS arguments (any containing `:=`) and the others, in order.
pub fn split_ros_args(args: &[String]) -> Result<(Vec<String>, RosArgs), NameError> {
    let mut rest = Vec::new();
    let mut ros = RosArgs::default();
    for a in args {
        let Some((from, to)) = a.split_once(":=") else {
            rest.push(a.clone());
            continue;
        };
        if from.is_empty() || to.is_empty() {
            return Err(NameError::Malformed(a.clone()));
        }
        match from {
            "__name" => ros.name = Some(to.into()),
            "__master" => ros.master = Some(to.into()),
            _ => ros.remaps.push((from.into(), to.into())),
        }
    }
    Ok((rest, ros))
}

/// A name made global: `points` → `/points`.
pub fn global(name: &str) -> String {
    if name.starts_with('/') { name.into() } else { format!("/{name}") }
}

impl Topics {
    fn slots(&mut self) -> [&mut String; 8] {
        [
            &mut self.points,
            &mut self.tf,
            &mut self.odom,
            &mut self.sub_points,
            &mut self.costmap,
            &mut self.classified,
            &mut self.dynamic_visu,
            &mut self.static_visu,
        ]
    }

    /// Applies `from:=to` remappings (`from` with or without its leading `/`).
    pub fn remap(&mut self, remaps: &[(String, String)]) -> Result<(), NameError> {
        remap_slots(self.slots().into_iter().collect(), remaps)
    }
}

/// Applies `from:=to` remappings to a node's topic names (`from` with or without its leading
/// `/`); a `from` that names none of them is an error listing them.
pub fn remap_slots(mut slots: Vec<&mut String>, remaps: &[(String, String)]) -> Result<(), NameError> {
    for (from, to) in remaps {
        let from_g = global(from);
        match slots.iter_mut().find(|s| ***s == from_g) {
            Some(s) => **s = global(to),
            None => {
                let known = slots.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ");
                return Err(NameError::Unknown { from: from.clone(), known });
            }
        }
    }
    Ok(())
}

/// The tf frames the node uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frames {
    /// The prior map's frame.
    pub map: String,
    /// The odometry frame.
    pub odom: String,
    /// The robot's base.
    pub base: String,
}

impl Default for Frames {
    fn default() -> Self {
        Frames { map: "map".into(), odom: "odom".into(), base: "base_link".into() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn ros_arguments_are_split_from_the_others_and_remap_topics() {
        let (rest, ros) =
            split_ros_args(&args(&["--map", "m.ply", "velodyne_points:=/os_cloud", "__name:=predictor"])).unwrap();
        assert_eq!(rest, ["--map", "m.ply"]);
        assert_eq!(ros.name.as_deref(), Some("predictor"));
        let mut t = Topics::default();
        t.remap(&ros.remaps).unwrap();
        assert_eq!(t.points, "/os_cloud");
        assert_eq!(t.costmap, "/plan_costmap_3D");
        let e = t.remap(&[("/nope".into(), "/x".into())]).unwrap_err();
        assert!(e.to_string().contains("/nope") && e.to_string().contains("/plan_costmap_3D"), "{e}");
        assert!(matches!(split_ros_args(&args(&[":=x"])), Err(NameError::Malformed(_))));
    }
}
