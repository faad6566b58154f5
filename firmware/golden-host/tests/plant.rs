//! The firmware's plant ([`TickedPlant`]) on the host: its measurements pass
//! the learner's checks whatever `tf`, and it follows the exact-switching
//! plant within the tick quantisation.

use mintime_board::{BoardPlant, ExactPlant};
use mintime_core::learn::Measurement;
use mintime_core::models::{acrobot, Acrobot};
use mintime_core::Schedule;
use mintime_golden::{plant::TickedPlant, setup};
use nalgebra::SVector;

type Firmware = TickedPlant<Acrobot<f32>, f32, 4, 1, 32, 1024>;

fn measurement(p: &impl BoardPlant, n: usize, tf: f64) -> Measurement<4, 1024> {
    let mut m = Measurement::<4, 1024>::new();
    m.clear();
    for i in 0..n {
        let s = p.sample(i).expect("sample");
        let x = SVector::<f64, 4>::from_column_slice(&s.1);
        m.push(s.0, &x).expect("capacity");
    }
    m.validate(tf).expect("the learner accepts the measurement");
    m
}

#[test]
fn terminal_sample_is_at_tf_on_and_off_the_grid() {
    let mut p = Box::new(Firmware::new(1e-3, 1).unwrap());
    p.configure(&setup(0.01)).unwrap();
    for signed in [
        &acrobot::PAPER_LEARNED[..], // tf = 7.593, on the grid
        &[-0.40937, 0.96761, -0.96523, 1.0291, -1.02713], // off the grid
        &[0.0105],                   // 10.5 ticks
        &[0.3, -0.4],                // 0.7 / 1e-3 in floating point
    ] {
        let s = Schedule::<32>::from_signed(signed).unwrap();
        let n = p.run(0, &s).unwrap();
        let last = p.sample(n - 1).unwrap();
        assert_eq!(last.0, s.tf(), "{signed:?}");
        assert!(p.sample(n).is_none());
        let m = measurement(&*p, n, s.tf());
        assert_eq!(m.len(), n);
        // Samples every 10 ticks before tf, then tf.
        let expected = (s.tf() / 0.01 - 1e-9).ceil() as usize + 1;
        assert_eq!(n, expected, "{signed:?}");
    }
    // A tenth of a tick: the start and the state at tf.
    let short = Schedule::<32>::from_signed(&[1e-4]).unwrap();
    assert_eq!(p.run(0, &short).unwrap(), 2);
    assert_eq!(p.sample(1).unwrap().0, 1e-4);
    // Within the rounding tolerance of zero ticks: refused.
    let tiny = Schedule::<32>::from_signed(&[1e-13]).unwrap();
    assert!(p.run(0, &tiny).is_err(), "shorter than the tick tolerance");
}

#[test]
fn follows_the_exact_plant_within_the_quantisation() {
    // On the 1 ms grid the switches are exact; only f32 RK4 differs.
    let signed = [-0.409, 0.968, -0.965, 1.029, -1.027, 1.208, -1.375, 0.571];
    let s = Schedule::<32>::from_signed(&signed).unwrap();
    let mut exact = Box::new(ExactPlant::<Acrobot<f64>, 4, 1, 1024>::new());
    exact.configure(&setup(0.01)).unwrap();
    let n = exact.run(0, &s).unwrap();
    let mut fw = Box::new(Firmware::new(1e-3, 1).unwrap());
    fw.configure(&setup(0.01)).unwrap();
    assert_eq!(fw.run(0, &s).unwrap(), n);
    for i in [0, n / 2, n - 1] {
        let (a, b) = (exact.sample(i).unwrap(), fw.sample(i).unwrap());
        assert!((a.0 - b.0).abs() < 1e-9);
        for (x, y) in a.1.iter().zip(b.1.iter()) {
            assert!((x - y).abs() < 2e-3, "{i}: {a:?} vs {b:?}");
        }
    }
    // Off the grid: the terminal state is at tf, between the ticks.
    let off = Schedule::<32>::from_signed(&[-0.4093, 0.9676, -0.2004]).unwrap();
    let m = fw.run(0, &off).unwrap();
    assert_eq!(fw.sample(m - 1).unwrap().0, off.tf());
    let mut bad = setup(0.0105);
    assert!(fw.configure(&bad).is_err(), "off the tick grid");
    bad = setup(0.01);
    bad.noise = 1e-3;
    assert!(fw.configure(&bad).is_err(), "noise");
}
