use readerlab_scenario::Scenario;
fn main() {
    let s = Scenario::load(std::path::Path::new("scenarios/sequential_touch.toml"), &[]).unwrap();
    let mut task = readerlab_tasks::build(&s.task).unwrap();
    let mut d = readerlab_demos::demonstrator(&s.task, &s.demos).unwrap();
    let n: u64 = std::env::args().nth(1).map(|v| v.parse().unwrap()).unwrap_or(20);
    let t = std::time::Instant::now();
    let mut ok = 0; let mut steps = 0;
    for i in 0..n {
        d.reset();
        let tr = readerlab_tasks::record(task.as_mut(), Some(i), |t, o| d.act(t, o)).unwrap();
        let touch = task.as_any().downcast_ref::<readerlab_tasks::sequential_touch::SequentialTouch>().unwrap();
        let success = touch.stage() == 3;
        if success { ok += 1 } else { println!("seed {i}: stage {} balls {:?}", touch.stage(), touch.balls()); }
        steps += tr.actions.len();
    }
    println!("{ok}/{n} succeeded, {steps} steps, {:.1} s", t.elapsed().as_secs_f64());
}
