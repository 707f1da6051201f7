use readerlab_sim::*;
fn main() {
    let model = ArmModel::bundled();
    let kin = Kinematics::new(&model);
    let mut cfg = SimConfig::default();
    cfg.solver_iterations = std::env::var("IT").map(|v| v.parse().unwrap()).unwrap_or(4);
    cfg.self_collision = std::env::var("SC").is_err();
    let mut w = ArmWorld::new(model, cfg).unwrap();
    println!("fk zero {:?}", kin.hand_tips(&[0.0; 6]));
    println!("rapier zero {:?}", w.hand_tips());
    let q = [-0.5, 0.3, 0.8, 0.5, -0.3, -0.8];
    w.reset(&q, &[[10.0, 0.0, 0.0]; 3]).unwrap();
    println!("angles after reset {:?}", w.joint_angles());
    println!("fk {:?}\nrapier {:?}", kin.hand_tips(&q), w.hand_tips());
    w.set_goals(&q);
    for _ in 0..5 { w.step(); }
    let a = w.joint_angles();
    println!("settled {:?}", a);
    println!("fk(meas) {:?}\nrapier {:?}", kin.hand_tips(&a), w.hand_tips());
    // step response
    w.reset(&[0.0; 6], &[[10.0, 0.0, 0.0]; 3]).unwrap();
    w.set_goals(&[-0.5, 0.0, 0.5, 0.5, 0.0, -0.5]);
    for i in 0..60 { w.substep(); if i % 4 == 3 { println!("t={:.4} {:?}", w.time(), w.joint_angles().map(|v| (v * 1000.0).round() / 1000.0)); } }
    let t = std::time::Instant::now();
    let n = 200;
    for k in 0..n { let s = if k % 2 == 0 { 1.0 } else { -1.0 }; w.set_goals(&[s * 0.5, -0.3, 0.5, -s * 0.5, 0.3, -0.5]); w.step(); }
    let el = t.elapsed().as_secs_f64();
    println!("{} control steps in {:.3} s: {:.0} steps/s, {:.2} us/substep", n, el, n as f64 / el, el / (n * 48) as f64 * 1e6);
}
