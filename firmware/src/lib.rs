//! The mintime board firmware for the ARM MPS2-AN386 (Cortex-M4F), as
//! QEMU emulates it: the board crate's service ([`mintime_board`]) over
//! the CMSDK APB UART0, executing each schedule in real time on the
//! board's timers, with a simulated acrobot computed on the board in `f32`
//! (the M4F's single-precision FPU) standing in for hardware.
//!
//! - [`hw`]: the timers, the interrupt numbers, the priority plan and the
//!   vector table;
//! - [`uart`]: the interrupt-driven UART through SPSC queues;
//! - [`rt`]: the switch, sample, plant, end and protocol tasks, and
//!   [`rt::RtPlant`], the board's plant;
//! - [`stack`]: stack painting to measure the high-water mark;
//! - the panic and hard-fault handlers: print through semihosting and exit
//!   QEMU with a failure code.
#![no_std]

use core::cell::UnsafeCell;

use mintime_board::Board;

pub mod hw;
pub mod rt;
pub mod uart;

/// Most intervals of a schedule: the core registry's, which every front
/// end shares.
pub const INTERVALS: usize = mintime_core::limits::CAPACITY;
/// Most samples of a trial (40 s at 100 Hz): the core registry's.
pub const SAMPLES: usize = mintime_core::limits::SAMPLES;

/// The board: decoder, service, encoder over the real-time plant.
pub type FirmwareBoard = Board<rt::RtPlant, INTERVALS>;

/// A static whose owner is fixed by the task structure (see [`rt`]), not
/// by a lock: every use states which task owns it.
pub struct Static<T>(UnsafeCell<T>);

// SAFETY: single core; each `Static` is used by one priority level at a
// time, as its users' SAFETY comments state.
unsafe impl<T> Sync for Static<T> {}

impl<T> Static<T> {
    /// A static holding `value`.
    pub const fn new(value: T) -> Self {
        Self(UnsafeCell::new(value))
    }

    /// The value.
    ///
    /// # Safety
    /// The caller is the value's current owner: no other reference to it
    /// is live, and no task that could preempt the caller uses it.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn get(&self) -> &mut T {
        // SAFETY: the caller's contract.
        unsafe { &mut *self.0.get() }
    }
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
