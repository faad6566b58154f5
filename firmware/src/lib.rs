//! The mintime board firmware for the ARM MPS2-AN386 (Cortex-M4F), as
//! QEMU emulates it: the core's board service ([`mintime_board`])
//! over the CMSDK APB UART0, with a simulated acrobot computed on the board
//! in `f32` (the M4F's single-precision FPU) standing in for hardware.
//!
//! - [`uart`]: a polled driver of the CMSDK APB UART (QEMU's
//!   `cmsdk-apb-uart` model);
//! - [`FirmwareBoard`]: the core's [`Board`] over the ticked plant
//!   ([`TickedPlant`]: the core's tick-driven executor, RK4 within each tick
//!   of [`TICK`] seconds, samples every `period` of the host's
//!   `SetPlantParams` (a whole number of ticks), the terminal state at the
//!   schedule's final time);
//! - [`board_storage`]: the board in a static (no heap, no large stack
//!   frame kept);
//! - [`stack`]: stack painting to measure the high-water mark;
//! - the panic and hard-fault handlers: print through semihosting and exit
//!   QEMU with a failure code.
#![no_std]

use core::mem::MaybeUninit;

use mintime_board::Board;
use mintime_core::models::Acrobot;
use mintime_golden::plant::TickedPlant;

pub mod uart;

/// Most intervals of a schedule (the host's `CAPACITY`).
pub const INTERVALS: usize = 32;
/// Most samples of a trial (the host's `SAMPLES`: 40 s at 100 Hz).
pub const SAMPLES: usize = 4096;
/// The executor's tick (s): switches are quantised to it.
pub const TICK: f64 = 1e-3;
/// RK4 steps per tick.
pub const SUBSTEPS: u32 = 1;

/// The board's plant: the acrobot in `f32`, ticked.
pub type FirmwarePlant = TickedPlant<Acrobot<f32>, f32, 4, 1, INTERVALS, SAMPLES>;
/// The board: decoder, service, encoder over [`FirmwarePlant`].
pub type FirmwareBoard = Board<FirmwarePlant, INTERVALS>;

struct Slot(core::cell::UnsafeCell<MaybeUninit<FirmwareBoard>>);
// SAFETY: single core, no interrupt handler touches it; handed out once.
unsafe impl Sync for Slot {}

static BOARD: Slot = Slot(core::cell::UnsafeCell::new(MaybeUninit::uninit()));
static TAKEN: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);

/// The board, built in its static the first time; `None` afterwards (one
/// owner).
pub fn board_storage() -> Option<&'static mut FirmwareBoard> {
    if TAKEN.swap(true, core::sync::atomic::Ordering::AcqRel) {
        return None;
    }
    let plant = FirmwarePlant::new(TICK, SUBSTEPS).ok()?;
    // SAFETY: `TAKEN` guarantees a single `&mut`.
    let slot = unsafe { &mut *BOARD.0.get() };
    Some(slot.write(Board::new(plant)))
}

/// Stack high-water measurement by painting.
pub mod stack {
    const PAINT: u32 = 0xDEAD_C0DE;

    extern "C" {
        static mut __sheap: u32;
        static _stack_start: u32;
    }

    fn bottom() -> *mut u32 {
        core::ptr::addr_of_mut!(__sheap)
    }

    /// The stack's top (its initial pointer).
    pub fn top() -> usize {
        // A linker symbol: only its address is taken.
        core::ptr::addr_of!(_stack_start) as usize
    }

    /// Paints the unused stack, from the end of the statics up to just
    /// below the current frame.
    #[inline(never)]
    pub fn paint() {
        let sp = cortex_m::register::msp::read() as usize;
        let mut p = bottom();
        while (p as usize) < sp - 512 {
            // SAFETY: RAM between the statics and the live stack is unused.
            unsafe {
                core::ptr::write_volatile(p, PAINT);
                p = p.add(1);
            }
        }
    }

    /// The deepest the stack has reached since [`paint`] (bytes below
    /// the top).
    pub fn high_water() -> usize {
        let mut p = bottom();
        // SAFETY: reads RAM between the statics and the stack.
        unsafe {
            while (p as usize) < top() && core::ptr::read_volatile(p) == PAINT {
                p = p.add(1);
            }
        }
        top() - p as usize
    }

    /// Bytes of statics (`.data` + `.bss`) from the start of RAM.
    pub fn statics() -> usize {
        bottom() as usize - 0x2000_0000
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m_semihosting::hprintln!("firmware panic: {}", info);
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[cortex_m_rt::exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    cortex_m_semihosting::hprintln!("firmware hard fault at pc {:#010x}", frame.pc());
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
