use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::solver::{solve_observed, Problem, Settings};
use mintime_core::Schedule;

#[test]
fn explore() {
    let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    let problem = Problem { model: &model, x0: acrobot::x0(), xf: acrobot::xf() };
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
    for settings in [Settings::default()] {
        let t = std::time::Instant::now();
        let sol = solve_observed::<_, 4, 1, 32>(&problem, &guess, &settings, &mut |p| if p.terminal_error < 0.02 { println!("{p:?}") }).unwrap();
        println!("{:?} {:?} tf={} err={:e} pg={:e} it={} passes={} {:?} {:?}", settings.strategy, sol.status, sol.tf, sol.terminal_error, sol.projected_gradient, sol.iterations, sol.trajectory_passes, sol.schedule.signed(0).collect::<Vec<_>>(), t.elapsed());
    }
}
