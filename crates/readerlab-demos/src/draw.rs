//! Terminal drawings of the 2-D tasks, for a human driving them in real time (the paper's
//! demonstrators watched a rendered scene). Plain text lines, so the teleoperation loop can
//! print them anywhere and tests can read them. The drawing is the task's own
//! [`Task::scene`] in characters ([`readerlab_tasks::scene::Scene::to_text`]): the car `@` on
//! the hill `.` with the goal flag `F`; the targets `R`, `G`, `B` (lower case once reached), the
//! robot `@` and a `*` at the tip of its heading arrow.

use readerlab_tasks::Task;

/// The scene of `task` in `width` × `height` characters, or `None` for a task without a 2-D
/// scene.
pub fn draw(task: &dyn Task, width: usize, height: usize) -> Option<Vec<String>> {
    task.scene()?.to_text(width, height)
}

#[cfg(test)]
mod tests {
    use super::*;
    use readerlab_scenario::TaskConfig;

    fn task(kind: &str) -> Box<dyn Task> {
        let mut task = readerlab_tasks::build(&TaskConfig::default_for(kind).unwrap()).unwrap();
        task.reset(Some(3));
        task
    }

    #[test]
    fn the_two_dimensional_tasks_are_drawn_with_their_glyphs() {
        let car = draw(task("po-mountain-car-continuous").as_ref(), 60, 16).unwrap();
        assert_eq!(car.len(), 16);
        assert!(car.iter().all(|line| line.chars().count() == 60));
        let text = car.concat();
        for glyph in ['@', 'F', '.'] {
            assert!(text.contains(glyph), "{glyph} missing:\n{}", car.join("\n"));
        }
        let reach = draw(task("sequential-reach").as_ref(), 40, 20).unwrap().concat();
        for glyph in ['@', 'R', 'G', 'B'] {
            assert!(reach.contains(glyph), "{glyph} missing:\n{reach}");
        }
        assert_eq!(draw(task("sequential-touch").as_ref(), 40, 20), None, "a 3-D scene has no terminal drawing");
    }
}
