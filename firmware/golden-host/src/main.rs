//! Prints the golden lines computed natively (see `mintime-golden`).
//! Run with the host's `--target` (the firmware workspace defaults to the
//! board's).

struct Out(String);

impl core::fmt::Write for Out {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.0.push_str(s);
        Ok(())
    }
}

fn main() {
    let mut plant = Box::new(
        mintime_golden::GoldenPlant::new(mintime_golden::CLOCK_HZ)
            .expect("the golden plant's settings are valid"),
    );
    let mut out = Out(String::new());
    mintime_golden::write_report(&mut out, &mut plant).expect("writing to a String");
    print!("{}", out.0);
}
