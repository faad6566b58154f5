//! An interrupt-driven driver of the CMSDK APB UART0 (ARM DDI0479C; QEMU's
//! `hw/char/cmsdk-apb-uart.c`) through two lock-free SPSC byte queues.
//!
//! | offset | name | bits |
//! | --- | --- | --- |
//! | `0x00` | DATA | write: send a byte; read: the received byte (clears RX full) |
//! | `0x04` | STATE | bit 0 TX full, bit 1 RX full, bits 2–3 overruns (write 1 to clear) |
//! | `0x08` | CTRL | bit 0 TX enable, bit 1 RX enable, bit 2 TX interrupt, bit 3 RX interrupt |
//! | `0x0C` | INTSTATUS / INTCLEAR | bit 0 TX, bit 1 RX (sticky until cleared) |
//! | `0x10` | BAUDDIV | divider of PCLK, at least 16 |
//!
//! - RX interrupt (priority [`crate::hw::PRIO_UART`]): clears its flag
//!   first, then moves every waiting byte into the RX queue (a full queue
//!   drops the byte and counts it: the host's retransmission covers it),
//!   and pends the protocol task.
//! - TX interrupt: the TX flag is raised when a byte has left (full to
//!   empty); the handler sends the next byte from the TX queue. The
//!   protocol task pends the handler after queueing bytes, so a spurious
//!   entry while a byte is still in flight does nothing.
//!
//! One byte each way, no FIFO: the queues do the buffering.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::NVIC;
use heapless::spsc::{Consumer, Producer, Queue};
use mintime_board::BoardIo;

use crate::hw::Irq;
use crate::Static;

/// UART0 of the MPS2 boards.
pub const UART0: usize = 0x4000_4000;

const DATA: usize = UART0;
const STATE: usize = UART0 + 0x04;
const CTRL: usize = UART0 + 0x08;
const INT: usize = UART0 + 0x0C;
const BAUDDIV: usize = UART0 + 0x10;

const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;
const OVERRUNS: u32 = 0b1100;
const INT_TX: u32 = 1 << 0;
const INT_RX: u32 = 1 << 1;

/// Bytes of each queue (one slot stays free).
pub const QUEUE: usize = 512;

/// Received bytes dropped because the RX queue was full.
pub static RX_DROPPED: AtomicU32 = AtomicU32::new(0);
/// Receive overruns the UART reported.
pub static OVERRUN: AtomicU32 = AtomicU32::new(0);

static RX: Static<Queue<u8, QUEUE>> = Static::new(Queue::new());
static TX: Static<Queue<u8, QUEUE>> = Static::new(Queue::new());
static RX_IN: Static<Option<Producer<'static, u8>>> = Static::new(None);
static TX_OUT: Static<Option<Consumer<'static, u8>>> = Static::new(None);

fn read(addr: usize) -> u32 {
    // SAFETY: a register of UART0.
    unsafe { core::ptr::read_volatile(addr as *const u32) }
}

fn write(addr: usize, value: u32) {
    // SAFETY: a register of UART0.
    unsafe { core::ptr::write_volatile(addr as *mut u32, value) }
}

/// The protocol task's ends of the queues.
pub struct Uart {
    rx: Consumer<'static, u8>,
    tx: Producer<'static, u8>,
}

impl Uart {
    /// Splits the queues, sets the baud rate and enables both directions
    /// with their interrupts. Call once, before the UART interrupts are
    /// unmasked; `None` the second time.
    pub fn take(baud: u32) -> Option<Self> {
        static TAKEN: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);
        if TAKEN.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: `TAKEN` makes this the only split, before any handler
        // that uses the halves can run.
        let (rx_in, rx_out) = unsafe { RX.get() }.split();
        // SAFETY: as above.
        let (tx_in, tx_out) = unsafe { TX.get() }.split();
        // SAFETY: the handlers are not running yet (masked).
        unsafe {
            *RX_IN.get() = Some(rx_in);
            *TX_OUT.get() = Some(tx_out);
        }
        write(BAUDDIV, (crate::hw::CLOCK_HZ / baud.max(1)).max(16));
        write(STATE, OVERRUNS);
        write(INT, INT_TX | INT_RX);
        write(CTRL, 0b1111);
        Some(Self {
            rx: rx_out,
            tx: tx_in,
        })
    }

    /// A received byte, if one is waiting.
    pub fn read_byte(&mut self) -> Option<u8> {
        self.rx.dequeue()
    }

    /// Queues a byte, waiting while the TX queue is full (the TX handler
    /// preempts the protocol task and drains it).
    pub fn write_byte(&mut self, byte: u8) {
        let mut b = byte;
        loop {
            match self.tx.enqueue(b) {
                Ok(()) => return,
                Err(back) => {
                    b = back;
                    NVIC::pend(Irq::Uart0Tx);
                }
            }
        }
    }

    /// Starts sending what is queued.
    pub fn flush(&mut self) {
        NVIC::pend(Irq::Uart0Tx);
    }
}

impl BoardIo for Uart {
    fn send(&mut self, frame: &[u8]) {
        for &b in frame {
            self.write_byte(b);
        }
        self.flush();
    }
}

/// The UART0 RX interrupt.
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn uart0_rx() {
    // Clear first: a byte that arrives while we read raises it again.
    write(INT, INT_RX);
    let state = read(STATE);
    if state & OVERRUNS != 0 {
        OVERRUN.fetch_add(1, Ordering::Relaxed);
        write(STATE, OVERRUNS);
    }
    // SAFETY: only this handler uses the RX producer.
    let Some(rx) = (unsafe { RX_IN.get() }).as_mut() else {
        return;
    };
    while read(STATE) & RX_FULL != 0 {
        let byte = read(DATA) as u8;
        if rx.enqueue(byte).is_err() {
            RX_DROPPED.fetch_add(1, Ordering::Relaxed);
        }
    }
    NVIC::pend(Irq::Protocol);
}

/// The UART0 TX interrupt.
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn uart0_tx() {
    write(INT, INT_TX);
    if read(STATE) & TX_FULL != 0 {
        return;
    }
    // SAFETY: only this handler uses the TX consumer.
    let Some(tx) = (unsafe { TX_OUT.get() }).as_mut() else {
        return;
    };
    if let Some(byte) = tx.dequeue() {
        // Raises the TX flag again once the byte has left.
        write(DATA, byte as u32);
    }
}
