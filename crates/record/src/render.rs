//! Top views of a recorded session: walls, furniture, actors with their recent tracks,
//! the robot and the current lidar points, as PNG and animated GIF.
