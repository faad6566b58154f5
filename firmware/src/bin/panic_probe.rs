//! Panics at once: `test.sh` checks that the panic handler exits QEMU
//! through semihosting with code 1 and prints the message.
#![no_std]
#![no_main]

use mintime_firmware as _; // the panic handler

#[cortex_m_rt::entry]
fn main() -> ! {
    let x = core::hint::black_box(0u32);
    if x == 0 {
        panic!("panic probe");
    }
    loop {
        cortex_m::asm::wfi();
    }
}
