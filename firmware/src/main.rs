//! The board image: serves the host over UART0, forever.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use mintime_firmware::uart::{Uart, UART0};

#[entry]
fn main() -> ! {
    // SAFETY: UART0 is this image's only user of the device.
    let mut uart = unsafe { Uart::new(UART0) };
    uart.enable(115_200);
    let Some(board) = mintime_firmware::board_storage() else {
        panic!("the board storage was taken twice");
    };
    loop {
        if let Some(byte) = uart.try_read() {
            board.receive(&[byte], &mut uart);
        }
    }
}
