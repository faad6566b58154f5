//! The golden trial's plant (the board's real-time tasks in their
//! zero-latency loop) on the host: its measurements pass the learner's
//! checks, and it follows the `f64` plant.

use mintime_board::{BoardPlant, ExactPlant};
use mintime_core::learn::Measurement;
use mintime_core::models::{acrobot, Acrobot};
use mintime_core::Schedule;
use mintime_golden::{setup, GoldenPlant, CLOCK_HZ};
use nalgebra::SVector;

fn run(p: &mut impl BoardPlant, s: &Schedule<32>) -> usize {
    p.start(0, s).unwrap();
    p.poll().unwrap().unwrap().samples
}

#[test]
fn the_golden_trial_is_bounded_against_the_f64_plant() {
    let s = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
    let mut exact = Box::new(ExactPlant::<Acrobot<f64>, 4, 1, 1024>::new());
    exact.configure(&setup(0.01)).unwrap();
    let n = run(&mut *exact, &s);
    let mut board = Box::new(GoldenPlant::new(CLOCK_HZ).unwrap());
    board.configure(&setup(0.01)).unwrap();
    assert_eq!(run(&mut *board, &s), n);
    let mut m = Measurement::<4, 1024>::new();
    let mut worst = 0.0f64;
    for i in 0..n {
        let (a, b) = (exact.sample(i).unwrap(), board.sample(i).unwrap());
        assert_eq!(a.0, b.0);
        for (x, y) in a.1.iter().zip(b.1.iter()) {
            worst = worst.max((x - y).abs());
        }
        m.push(b.0, &SVector::<f64, 4>::from_column_slice(&b.1))
            .unwrap();
    }
    m.validate(s.tf())
        .expect("the learner accepts the measurement");
    println!("golden trial vs the f64 plant: largest difference {worst:.3e} over {n} samples");
    assert!(worst < 2e-5, "{worst:e}");
    // Off the 40 ns grid: the terminal sample is still at tf.
    let off = Schedule::<32>::from_signed(&[-0.40937, 0.96761, -0.965_234_567]).unwrap();
    let k = run(&mut *board, &off);
    assert_eq!(board.sample(k - 1).unwrap().0, off.tf());
}
