//! The board image: serves the host over UART0, forever. Every job runs in
//! an interrupt (see [`mintime_firmware::hw`] for the priority plan);
//! thread mode only sleeps.
#![no_std]
#![no_main]

use core::mem::MaybeUninit;

use cortex_m_rt::entry;
use mintime_board::Board;
use mintime_firmware::{rt, uart::Uart, FirmwareBoard, Static};

static BOARD: Static<MaybeUninit<FirmwareBoard>> = Static::new(MaybeUninit::uninit());

#[entry]
fn main() -> ! {
    let Some(mut p) = cortex_m::Peripherals::take() else {
        panic!("the core peripherals were taken twice");
    };
    let (Some(plant), Some(uart)) = (rt::RtPlant::take(), Uart::take(115_200)) else {
        panic!("the plant or the UART was taken twice");
    };
    // SAFETY: `main` runs once, before any task; the board is handed to
    // the protocol task below and never touched here again.
    let board = unsafe { BOARD.get() }.write(Board::new(plant));
    rt::serve(board, uart);
    rt::init(&mut p.NVIC, &mut p.SCB);
    loop {
        cortex_m::asm::wfi();
    }
}
