//! 170 MHz system clock from the 16 MHz HSI (RM0440 §6.2 and §7.4): range 1 boost mode,
//! four flash wait states, PLL `16 MHz / 4 × 85 / 2`, AHB and APB at 170 MHz.

use stm32g4::stm32g474::{FLASH, PWR, RCC};

/// Core, AHB, APB1 and APB2 clock after [`init`], Hz.
pub const SYSCLK_HZ: u32 = 170_000_000;

/// Switch to 170 MHz. The AHB runs at half speed for the switch, as RM0440 asks when going
/// above 80 MHz in boost mode, then at full speed.
pub fn init(rcc: &RCC, pwr: &PWR, flash: &FLASH) {
    rcc.apb1enr1().modify(|_, w| w.pwren().set_bit());
    // range 1 boost (R1MODE = 0) for 170 MHz
    pwr.cr5().modify(|_, w| w.r1mode().clear_bit());
    flash.acr().modify(|_, w| {
        w.latency()
            .wait4()
            .prften()
            .set_bit()
            .icen()
            .set_bit()
            .dcen()
            .set_bit()
    });
    while !flash.acr().read().latency().is_wait4() {}
    rcc.cr().modify(|_, w| w.hsion().set_bit());
    while rcc.cr().read().hsirdy().bit_is_clear() {}
    rcc.pllcfgr().write(|w| {
        w.pllsrc()
            .hsi16()
            .pllm()
            .div4()
            .plln()
            .div85()
            .pllr()
            .div2()
            .pllren()
            .set_bit()
    });
    rcc.cr().modify(|_, w| w.pllon().set_bit());
    while rcc.cr().read().pllrdy().bit_is_clear() {}
    rcc.cfgr().modify(|_, w| w.hpre().div2());
    rcc.cfgr().modify(|_, w| w.sw().pll());
    while !rcc.cfgr().read().sws().is_pll() {}
    // at least 1 µs at half speed before the full-speed AHB
    cortex_m::asm::delay(SYSCLK_HZ / 2 / 1_000_000 + 1);
    rcc.cfgr()
        .modify(|_, w| w.hpre().div1().ppre1().div1().ppre2().div1());
}
