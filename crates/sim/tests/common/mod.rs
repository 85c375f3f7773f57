//! Small worlds shared by the integration tests.
#![allow(dead_code)]

/// A closed 20 × 20 m room, no furniture, goals at two corners, tour `tour`.
pub fn empty_room(tour: &str) -> String {
    let mut s = format!(
        "name = \"empty\"\nbounds = {{ min = [0.0, 0.0], max = [20.0, 20.0] }}\nrobot = {{ position = [10.0, 10.0], yaw_deg = 0.0 }}\ntour = {{ waypoints = {tour} }}\n"
    );
    for (n, a, b) in
        [("s", [0, 0], [20, 0]), ("e", [20, 0], [20, 20]), ("n", [20, 20], [0, 20]), ("w", [0, 20], [0, 0])]
    {
        s += &format!("[[walls]]\nname = \"{n}\"\nfrom = [{}.0, {}.0]\nto = [{}.0, {}.0]\n", a[0], a[1], b[0], b[1]);
    }
    s += "[[rooms]]\nname = \"room\"\nrect = { min = [0.0, 0.0], max = [20.0, 20.0] }\n";
    s += "[[goals]]\nname = \"a\"\nposition = [2.0, 2.0]\n[[goals]]\nname = \"b\"\nposition = [18.0, 18.0]\n";
    s
}

/// The empty room with one extra TOML snippet appended (arrays of tables).
pub fn room_with(extra: &str) -> String {
    format!("{}\n{extra}", empty_room("[]"))
}
