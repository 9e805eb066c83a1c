//! Pin map (Nucleo-G474RE), alternate functions from the STM32G474 datasheet (DS12288 table 13).
//!
//! | pin | function | AF |
//! |---|---|---|
//! | PA8, PA9 | TIM1_CH1, TIM1_CH2: axis 0 high sides | 6 |
//! | PB13, PB14 | TIM1_CH1N, TIM1_CH2N: axis 0 low sides | 6 |
//! | PC6, PC7 | TIM8_CH1, TIM8_CH2: axis 1 high sides | 4 |
//! | PC10, PC11 | TIM8_CH1N, TIM8_CH2N: axis 1 low sides | 4 |
//! | PA6, PA7 | TIM3_CH1, TIM3_CH2: axis 0 encoder A/B | 2 |
//! | PB6, PB7 | TIM4_CH1, TIM4_CH2: axis 1 encoder A/B | 2 |
//! | PA0, PA1, PB1 | ADC1_IN1, ADC1_IN2, ADC1_IN12: currents, bus voltage | analog |

use stm32g4::stm32g474::{GPIOA, GPIOB, GPIOC};

/// Put pins `$n` of `$port` in alternate function `$af`, very high speed.
macro_rules! alternate {
    ($port:expr, $($n:literal => $af:ident),* $(,)?) => {{
        let p = $port;
        $(
            p.ospeedr().modify(|_, w| w.ospeedr($n).very_high_speed());
            if $n < 8 {
                p.afrl().modify(|_, w| w.afr($n).$af());
            } else {
                p.afrh().modify(|_, w| w.afr($n % 8).$af());
            }
            p.moder().modify(|_, w| w.moder($n).alternate());
        )*
    }};
}

/// Configure every pin above (the GPIO clocks must be on).
pub fn init(a: &GPIOA, b: &GPIOB, c: &GPIOC) {
    alternate!(a, 8 => af6, 9 => af6, 6 => af2, 7 => af2);
    alternate!(b, 13 => af6, 14 => af6, 6 => af2, 7 => af2);
    alternate!(c, 6 => af4, 7 => af4, 10 => af4, 11 => af4);
    a.moder()
        .modify(|_, w| w.moder(0).analog().moder(1).analog());
    b.moder().modify(|_, w| w.moder(1).analog());
}
