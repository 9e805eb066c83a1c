//! The MPS2 boards' CMSDK APB UART (ARM DDI 0479, section 4.3), polled: UART0 at `0x4000_4000`,
//! which QEMU connects to its first `-serial` device.

use core::ptr::{read_volatile, write_volatile};

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;
const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

/// One CMSDK UART.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// UART0, enabled for transmit and receive. `bauddiv` = PCLK / baud (at least 16; QEMU does
    /// not model the rate).
    pub fn uart0(bauddiv: u32) -> Self {
        let u = Self { base: 0x4000_4000 };
        u.write(BAUDDIV, bauddiv.max(16));
        u.write(CTRL, CTRL_TX_EN | CTRL_RX_EN);
        u
    }

    fn read(&self, offset: usize) -> u32 {
        // SAFETY: `base + offset` is a register of the CMSDK UART mapped on this board;
        // reads have no side effect beyond the UART's own (DATA pops the received byte).
        unsafe { read_volatile((self.base + offset) as *const u32) }
    }

    fn write(&self, offset: usize, value: u32) {
        // SAFETY: as in `read`; the UART is owned by this driver alone.
        unsafe { write_volatile((self.base + offset) as *mut u32, value) }
    }

    /// The received byte, if one is waiting.
    pub fn try_read(&self) -> Option<u8> {
        (self.read(STATE) & STATE_RX_FULL != 0).then(|| self.read(DATA) as u8)
    }

    /// Send `bytes`, waiting while the transmitter is full.
    pub fn write_all(&self, bytes: &[u8]) {
        for &b in bytes {
            while self.read(STATE) & STATE_TX_FULL != 0 {}
            self.write(DATA, u32::from(b));
        }
    }
}
