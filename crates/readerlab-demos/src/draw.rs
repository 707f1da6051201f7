//! Terminal drawings of the 2-D tasks, for a human driving them in real time (the paper's
//! demonstrators watched a rendered scene). Plain text lines, so the teleoperation loop can
//! print them anywhere and tests can read them.

use readerlab_tasks::Task;
use readerlab_tasks::mountain_car::MountainCar;
use readerlab_tasks::sequential_reach::SequentialReach;

/// The scene of `task` in `width` × `height` characters, or `None` for a task without a
/// terminal drawing.
pub fn draw(task: &dyn Task, width: usize, height: usize) -> Option<Vec<String>> {
    let (width, height) = (width.max(8), height.max(4));
    if let Some(car) = task.as_any().downcast_ref::<MountainCar>() {
        return Some(mountain_car(car, width, height));
    }
    if let Some(reach) = task.as_any().downcast_ref::<SequentialReach>() {
        return Some(sequential_reach(reach, width, height));
    }
    None
}

/// The hill `sin(hill_frequency · x)` across the track, the goal flag `F` and the car `@`.
fn mountain_car(car: &MountainCar, width: usize, height: usize) -> Vec<String> {
    let c = car.config();
    let mut grid = vec![vec![' '; width]; height];
    let column_x = |i: usize| c.min_position + (c.max_position - c.min_position) * i as f64 / (width - 1) as f64;
    let row_of = |x: f64| {
        let y = (c.hill_frequency * x).sin(); // in [-1, 1]
        ((1.0 - y) / 2.0 * (height - 2) as f64).round() as usize + 1
    };
    for (i, x) in (0..width).map(|i| (i, column_x(i))) {
        grid[row_of(x)][i] = '.';
    }
    let column = |x: f64| (((x - c.min_position) / (c.max_position - c.min_position)) * (width - 1) as f64).round().clamp(0.0, (width - 1) as f64) as usize;
    let goal = column(c.goal_position);
    grid[row_of(c.goal_position) - 1][goal] = 'F';
    let x = car.position();
    grid[row_of(x) - 1][column(x)] = '@';
    grid.into_iter().map(|row| row.into_iter().collect()).collect()
}

/// The field seen from above (y up): targets `R`, `G`, `B` (lower case once reached), the robot
/// `@` and a `*` one cell ahead of it in its heading.
fn sequential_reach(reach: &SequentialReach, width: usize, height: usize) -> Vec<String> {
    let size = reach.config().field_size;
    let (inner_w, inner_h) = (width - 2, height - 2);
    let cell = |p: [f64; 2]| {
        let col = ((p[0] / size) * (inner_w - 1) as f64).round().clamp(0.0, (inner_w - 1) as f64) as usize;
        let row = ((1.0 - p[1] / size) * (inner_h - 1) as f64).round().clamp(0.0, (inner_h - 1) as f64) as usize;
        (row + 1, col + 1)
    };
    let mut grid = vec![vec![' '; width]; height];
    for (r, row) in grid.iter_mut().enumerate() {
        for (col, ch) in row.iter_mut().enumerate() {
            let edge_row = r == 0 || r == height - 1;
            let edge_col = col == 0 || col == width - 1;
            *ch = match (edge_row, edge_col) {
                (true, true) => '+',
                (true, false) => '-',
                (false, true) => '|',
                _ => ' ',
            };
        }
    }
    let order = reach.order();
    let reached = &order[..reach.stage().min(3)];
    for (i, (letter, target)) in ['R', 'G', 'B'].into_iter().zip(reach.targets()).enumerate() {
        let (r, col) = cell(target);
        grid[r][col] = if reached.contains(&i) { letter.to_ascii_lowercase() } else { letter };
    }
    let position = reach.position();
    let heading = reach.heading();
    let step = size / inner_w.min(inner_h) as f64 * 1.5;
    let ahead = cell([position[0] + step * heading.cos(), position[1] + step * heading.sin()]);
    let here = cell(position);
    if ahead != here {
        grid[ahead.0][ahead.1] = '*';
    }
    grid[here.0][here.1] = '@';
    grid.into_iter().map(|row| row.into_iter().collect()).collect()
}
