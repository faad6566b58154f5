use mintime_core::learn::{exact::ExactLearner, paper::PaperLearner, Learner, LearnSettings, Measurement, Plant, SimulatedPlant};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::Schedule;

fn run<L: Learner<4, 32>>(l: &mut L, plant: &mut SimulatedPlant<Acrobot<f64>, 4, 1>, trials: usize) {
    let mut m = Measurement::<4, 4096>::new();
    for t in 0..trials {
        let s = l.next_schedule();
        plant.run(t, &s, &mut m).unwrap();
        let o = l.record(&m).unwrap();
        if t % 50 == 0 || o.converged || t < 10 { println!("{o:?}"); }
        if o.converged { break; }
    }
    println!("{:?}", l.state().schedule.signed(0).collect::<Vec<_>>());
}

#[test]
fn explore() {
    let model = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
    let truth = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    let mut plant = SimulatedPlant::<_, 4, 1>::new(truth, acrobot::x0(), 0.01, 0.0, 1).unwrap();
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let t = std::time::Instant::now();
    let mut l = PaperLearner::<_, 4, 1, 32>::new(&model, acrobot::x0(), acrobot::xf(), &guess, LearnSettings::default()).unwrap();
    run(&mut l, &mut plant, 3000);
    println!("paper {:?}", t.elapsed());
    let t = std::time::Instant::now();
    let mut l = ExactLearner::<_, 4, 1, 5, 32>::new(&model, acrobot::x0(), acrobot::xf(), &guess, LearnSettings::default()).unwrap();
    run(&mut l, &mut plant, 30);
    println!("exact {:?} {:?}", t.elapsed(), l.state().parameters);
}
