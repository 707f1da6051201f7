use readerlab_scenario::{SequentialTouchConfig, DemosConfig, TaskConfig};
use readerlab_tasks::Task;
use readerlab_tasks::sequential_touch::SequentialTouch;
fn run(substep: f64, it: u32, expert: bool) -> Vec<[nalgebra::Vector3<f64>; 2]> {
    let targets = vec![[0.16, 0.12, -0.06], [0.18, -0.12, -0.04], [0.15, 0.1, 0.02]];
    let config = SequentialTouchConfig { substep, solver_iterations: it, targets: Some(targets), ..SequentialTouchConfig::default() };
    let mut t = SequentialTouch::new(config.clone()).unwrap();
    let mut d = readerlab_demos::demonstrator(&TaskConfig::SequentialTouch(config), &DemosConfig::default()).unwrap();
    let mut obs = t.reset(Some(0));
    let mut tips = vec![t.world().hand_tips()];
    for k in 0..30 {
        let a: Vec<f32> = if expert { d.act(&t, &obs) } else { let s = if k < 15 { 0.5f32 } else { -0.5 }; vec![-s, -0.3 * s, 0.4 * s, s, 0.3 * s, -0.4 * s] };
        let st = t.step(&a).unwrap();
        obs = st.observation;
        tips.push(t.world().hand_tips());
        if st.terminated || st.truncated { break; }
    }
    tips
}
fn main() {
    for expert in [false, true] { for it in [1, 2, 4] {
        let a = run(1.0 / 240.0, it, expert); let b = run(1.0 / 480.0, it, expert);
        let w = a.iter().zip(&b).map(|(x, y)| (x[0] - y[0]).norm().max((x[1] - y[1]).norm())).fold(0.0, f64::max);
        println!("expert {expert} it {it}: len {} {} worst {:.3} mm", a.len(), b.len(), w * 1e3);
    }}
}
