//! A polled driver of the CMSDK APB UART (ARM DDI0479C; QEMU's
//! `hw/char/cmsdk-apb-uart.c`). Registers, from the base:
//!
//! | offset | name | bits |
//! | --- | --- | --- |
//! | `0x00` | DATA | write: send a byte; read: the received byte (clears RX full) |
//! | `0x04` | STATE | bit 0 TX full, bit 1 RX full, bits 2–3 overruns (write 1 to clear) |
//! | `0x08` | CTRL | bit 0 TX enable, bit 1 RX enable (bits 2–6 interrupt enables) |
//! | `0x10` | BAUDDIV | divider of PCLK, at least 16 (QEMU sends nothing below) |
//!
//! One byte each way, no FIFO. QEMU holds further input back while RX is
//! full, so a polling loop loses nothing; on hardware the host's
//! retransmissions cover an overrun.

use mintime_board::BoardIo;

/// UART0 of the MPS2 boards.
pub const UART0: usize = 0x4000_4000;
/// The MPS2's peripheral clock (Hz).
pub const PCLK: u32 = 25_000_000;

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;

const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;
const OVERRUNS: u32 = 0b1100;

/// A CMSDK APB UART.
pub struct Uart {
    base: usize,
    /// Receive overruns seen (bytes lost).
    pub overruns: u32,
}

impl Uart {
    /// The UART at `base`.
    ///
    /// # Safety
    /// `base` must be a CMSDK APB UART that nothing else drives.
    pub const unsafe fn new(base: usize) -> Self {
        Self { base, overruns: 0 }
    }

    fn read(&self, offset: usize) -> u32 {
        // SAFETY: a device register of this UART (see `new`).
        unsafe { core::ptr::read_volatile((self.base + offset) as *const u32) }
    }

    fn write(&mut self, offset: usize, value: u32) {
        // SAFETY: a device register of this UART (see `new`).
        unsafe { core::ptr::write_volatile((self.base + offset) as *mut u32, value) }
    }

    /// Sets the baud rate and enables both directions.
    pub fn enable(&mut self, baud: u32) {
        let div = (PCLK / baud.max(1)).max(16);
        self.write(BAUDDIV, div);
        self.write(STATE, OVERRUNS);
        self.write(CTRL, 0b11);
    }

    /// A received byte, if one is waiting.
    pub fn try_read(&mut self) -> Option<u8> {
        let state = self.read(STATE);
        if state & OVERRUNS != 0 {
            self.overruns += 1;
            self.write(STATE, OVERRUNS);
        }
        if state & RX_FULL != 0 {
            Some(self.read(DATA) as u8)
        } else {
            None
        }
    }

    /// Sends a byte, waiting while the transmitter is full.
    pub fn write_byte(&mut self, byte: u8) {
        while self.read(STATE) & TX_FULL != 0 {}
        self.write(DATA, byte as u32);
    }
}

impl BoardIo for Uart {
    fn send(&mut self, frame: &[u8]) {
        for &b in frame {
            self.write_byte(b);
        }
    }
}
