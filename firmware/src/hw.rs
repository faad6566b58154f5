//! The MPS2-AN386's timers, its interrupt numbers and priorities, and the
//! interrupt part of the vector table (QEMU's `hw/arm/mps2.c`,
//! `hw/timer/cmsdk-apb-timer.c`, `hw/timer/cmsdk-apb-dualtimer.c`; ARM
//! DDI0479C). Every timer counts down at the 25 MHz peripheral clock.
//!
//! | device | base | IRQ | use |
//! | --- | --- | --- | --- |
//! | APB timer 0 | `0x4000_0000` | 8 | the switch task: one-shot to the next switching instant |
//! | APB timer 1 | `0x4000_1000` | 9 | the sample task: periodic at the sample period |
//! | dual timer, timer 1 | `0x4000_2000` | (10, unused) | the time base: free-running 32-bit, no interrupt |
//! | SysTick | core | exception 15 | the plant task: the simulated plant's 1 ms control tick |
//! | UART0 | `0x4000_4000` | RX 0, TX 1 | the host link ([`crate::uart`]) |
//! | — | — | 30 | the protocol task (software, pended by the UART and at a trial's end) |
//! | — | — | 31 | the end task (software, pended by the switch task at `tf`) |
//!
//! # Priority plan
//!
//! Lower numbers preempt higher ones; only the top three bits are used, so
//! the plan holds on any Cortex-M4 (QEMU implements eight bits, silicon
//! usually three or four).
//!
//! | priority | tasks | why |
//! | --- | --- | --- |
//! | `0x00` | switch | nothing may delay a switch: it preempts everything and shares no lock |
//! | `0x40` | sample, plant, end | they share the simulated plant and the sampler, and never preempt each other |
//! | `0x80` | UART RX, UART TX | bytes to and from the SPSC queues only |
//! | `0xC0` | protocol | decoding, the service, encoding: the lowest priority, so it never delays a switch or a sample |
//!
//! Thread mode only sleeps (`wfi`). Every queue between priorities is a
//! lock-free single-producer single-consumer one, and a trial's state
//! changes hands through an atomic phase (see [`crate::rt`]). The one mask:
//! the few instructions that start a trial (read `t0`, arm the first
//! switch and the periodic timers) run with BASEPRI at [`PRIO_UART`], so
//! that a UART interrupt cannot split them; the switch and sample tasks
//! are never masked.

use cortex_m::interrupt::InterruptNumber;

/// The peripheral clock of the timers and the UART (Hz).
pub const CLOCK_HZ: u32 = 25_000_000;

/// The NVIC interrupts this image uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum Irq {
    /// UART0 receive.
    Uart0Rx = 0,
    /// UART0 transmit.
    Uart0Tx = 1,
    /// APB timer 0: switches.
    Timer0 = 8,
    /// APB timer 1: samples.
    Timer1 = 9,
    /// Software: the protocol task.
    Protocol = 30,
    /// Software: the end of a trial.
    End = 31,
}

// SAFETY: each number is an external interrupt of the AN386 (32 lines).
unsafe impl InterruptNumber for Irq {
    fn number(self) -> u16 {
        self as u16
    }
}

/// Priority of the switch task.
pub const PRIO_SWITCH: u8 = 0x00;
/// Priority of the sample, plant and end tasks.
pub const PRIO_SAMPLE: u8 = 0x40;
/// Priority of the UART handlers.
pub const PRIO_UART: u8 = 0x80;
/// Priority of the protocol task.
pub const PRIO_PROTOCOL: u8 = 0xC0;

fn read(addr: usize) -> u32 {
    // SAFETY: a device register of the AN386 (the callers' constants).
    unsafe { core::ptr::read_volatile(addr as *const u32) }
}

fn write(addr: usize, value: u32) {
    // SAFETY: a device register of the AN386 (the callers' constants).
    unsafe { core::ptr::write_volatile(addr as *mut u32, value) }
}

/// A CMSDK APB timer: `CTRL` (bit 0 enable, bit 3 interrupt enable),
/// `VALUE`, `RELOAD`, `INTSTATUS`/`INTCLEAR` (bit 0).
#[derive(Clone, Copy, Debug)]
pub struct ApbTimer {
    base: usize,
}

/// APB timer 0.
pub const TIMER0: ApbTimer = ApbTimer { base: 0x4000_0000 };
/// APB timer 1.
pub const TIMER1: ApbTimer = ApbTimer { base: 0x4000_1000 };

impl ApbTimer {
    const CTRL: usize = 0x0;
    const VALUE: usize = 0x4;
    const RELOAD: usize = 0x8;
    const INT: usize = 0xC;

    /// Stops the timer and clears its interrupt.
    pub fn stop(&self) {
        write(self.base + Self::CTRL, 0);
        write(self.base + Self::RELOAD, 0);
        write(self.base + Self::INT, 1);
    }

    /// One-shot mode (`RELOAD = 0`), interrupts enabled; counting starts
    /// with the first [`Self::fire_in`].
    pub fn start_one_shot(&self) {
        write(self.base + Self::CTRL, 0);
        write(self.base + Self::RELOAD, 0);
        write(self.base + Self::VALUE, 0);
        write(self.base + Self::INT, 1);
        write(self.base + Self::CTRL, 0b1001);
    }

    /// In one-shot mode: fires `counts ≥ 1` counts from now (writing
    /// `VALUE` restarts the count).
    #[inline(always)]
    pub fn fire_in(&self, counts: u32) {
        write(self.base + Self::VALUE, counts.max(1));
    }

    /// Periodic: first fires `period − 1` counts from now, then every
    /// `period` (QEMU's model: a write of `RELOAD` restarts the count, an
    /// expiry holds zero one count before it reloads).
    pub fn start_periodic(&self, period: u32) {
        write(self.base + Self::CTRL, 0);
        write(self.base + Self::INT, 1);
        write(self.base + Self::RELOAD, period.max(2) - 1);
        write(self.base + Self::CTRL, 0b1001);
    }

    /// Clears the interrupt.
    #[inline(always)]
    pub fn clear(&self) {
        write(self.base + Self::INT, 1);
    }

    /// Whether the timer has expired since the last [`Self::clear`].
    pub fn expired(&self) -> bool {
        read(self.base + Self::INT) & 1 != 0
    }
}

/// The time base: the dual timer's first timer, free-running, 32-bit, no
/// prescaler, no interrupt. [`now`] counts up at 25 MHz and wraps every
/// 171.8 s; a trial takes differences only (at most 85 s).
pub fn start_time_base() {
    const CONTROL: usize = 0x4000_2008;
    // Enable (bit 7), free-running (bit 6 = 0), no interrupt (bit 5 = 0),
    // prescale 1 (bits 3:2 = 0), 32-bit (bit 1).
    write(CONTROL, 0x82);
}

/// The time base's count.
#[inline(always)]
pub fn now() -> u32 {
    const VALUE: usize = 0x4000_2004;
    !read(VALUE)
}

/// One entry of the interrupt vector table.
#[derive(Clone, Copy)]
pub union Vector {
    handler: unsafe extern "C" fn(),
    reserved: usize,
}

extern "C" {
    fn DefaultHandler();
}

const fn handler(f: unsafe extern "C" fn()) -> Vector {
    Vector { handler: f }
}

const NONE: Vector = Vector { reserved: 0 };

/// The 32 external interrupts of the AN386 (cortex-m-rt's `device`
/// feature leaves this table to the image).
#[link_section = ".vector_table.interrupts"]
#[no_mangle]
pub static __INTERRUPTS: [Vector; 32] = {
    let mut v = [NONE; 32];
    let mut i = 0;
    while i < 32 {
        v[i] = handler(DefaultHandler);
        i += 1;
    }
    v[Irq::Uart0Rx as usize] = handler(crate::uart::uart0_rx);
    v[Irq::Uart0Tx as usize] = handler(crate::uart::uart0_tx);
    v[Irq::Timer0 as usize] = handler(crate::rt::switch_task);
    v[Irq::Timer1 as usize] = handler(crate::rt::sample_task);
    v[Irq::Protocol as usize] = handler(crate::rt::protocol_task);
    v[Irq::End as usize] = handler(crate::rt::end_task);
    v
};
