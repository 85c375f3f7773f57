//! The label set of the paper and the simulator's ground-truth categories.

use serde::{Deserialize, Serialize};

/// Automatic annotation label of a lidar point (paper §III-B; `myhal_sym.yaml` in the
/// original code). The numeric values are those stored in the `classif` PLY field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum Label {
    /// Not classified; ignored by the 3D loss.
    #[default]
    Uncertain = 0,
    /// The floor.
    Ground = 1,
    /// Permanent structure: walls, fixed furniture ("still" in the original code).
    Permanent = 2,
    /// Objects that move between sessions but not during one: chairs, tables, people standing ("longT").
    Movable = 3,
    /// Objects moving during the session: walking people ("shortT").
    Dynamic = 4,
}

impl Label {
    /// All labels in numeric order.
    pub const ALL: [Label; 5] = [Label::Uncertain, Label::Ground, Label::Permanent, Label::Movable, Label::Dynamic];

    /// The label with this `classif` value, if any.
    pub fn from_u8(value: u8) -> Option<Label> {
        Label::ALL.get(value as usize).copied()
    }

    /// The `classif` value.
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// Lower-case name used in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Label::Uncertain => "uncertain",
            Label::Ground => "ground",
            Label::Permanent => "permanent",
            Label::Movable => "movable",
            Label::Dynamic => "dynamic",
        }
    }
}

/// Ground-truth category of a simulated lidar point. Values follow the original Gazebo
/// plugin (`custom_velodyne.cpp`): 0 ground, 1 chair, 2 moving person, 3 still person,
/// 4 table, 5 wall, 6 door. Stored in the `cat` PLY field of simulated frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum SimCategory {
    /// The floor.
    Ground = 0,
    /// A chair.
    Chair = 1,
    /// A walking person.
    MovingPerson = 2,
    /// A person standing still.
    StillPerson = 3,
    /// A table.
    Table = 4,
    /// A wall or other permanent structure.
    Wall = 5,
    /// A door.
    Door = 6,
}

impl SimCategory {
    /// All categories in numeric order.
    pub const ALL: [SimCategory; 7] = [
        SimCategory::Ground,
        SimCategory::Chair,
        SimCategory::MovingPerson,
        SimCategory::StillPerson,
        SimCategory::Table,
        SimCategory::Wall,
        SimCategory::Door,
    ];

    /// The category with this value, if any.
    pub fn from_u8(value: u8) -> Option<SimCategory> {
        SimCategory::ALL.get(value as usize).copied()
    }

    /// The stored value.
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            SimCategory::Ground => "ground",
            SimCategory::Chair => "chair",
            SimCategory::MovingPerson => "moving_person",
            SimCategory::StillPerson => "still_person",
            SimCategory::Table => "table",
            SimCategory::Wall => "wall",
            SimCategory::Door => "door",
        }
    }

    /// The label an ideal annotator would give this category.
    ///
    /// ground → ground; wall, door → permanent; table, chair, still person → movable;
    /// moving person → dynamic. The original code (`gt_sogm.py`) maps doors to movable
    /// (`[1,3,4,3,3,2,3]`); we treat our doors as part of the building, since the
    /// simulator never moves them.
    pub fn ideal_label(self) -> Label {
        match self {
            SimCategory::Ground => Label::Ground,
            SimCategory::Wall | SimCategory::Door => Label::Permanent,
            SimCategory::Chair | SimCategory::Table | SimCategory::StillPerson => Label::Movable,
            SimCategory::MovingPerson => Label::Dynamic,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip() {
        for l in Label::ALL {
            assert_eq!(Label::from_u8(l.as_u8()), Some(l));
        }
        assert_eq!(Label::from_u8(5), None);
        for c in SimCategory::ALL {
            assert_eq!(SimCategory::from_u8(c.as_u8()), Some(c));
        }
        assert_eq!(SimCategory::from_u8(7), None);
    }

    #[test]
    fn ideal_labels() {
        let got: Vec<u8> = SimCategory::ALL.iter().map(|c| c.ideal_label().as_u8()).collect();
        assert_eq!(got, vec![1, 3, 4, 3, 3, 2, 2]);
    }
}
