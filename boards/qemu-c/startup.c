/* Minimal Cortex-M4F start-up for QEMU mps2-an386: the vector table, the reset handler
 * (copy .data, zero .bss, enable the FPU, call main, exit through semihosting) and a fault
 * handler that exits QEMU with a failure status. */
#include <stdint.h>

#include "semihosting.h"

extern uint32_t _data_load[], _data_start[], _data_end[], _bss_start[], _bss_end[];
extern uint32_t _stack_top[];
int main(void);

void reset_handler(void);
void fault_handler(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))_stack_top, /* initial SP */
    reset_handler,              /* reset */
    fault_handler,              /* NMI */
    fault_handler,              /* HardFault */
    fault_handler,              /* MemManage */
    fault_handler,              /* BusFault */
    fault_handler,              /* UsageFault */
};

void reset_handler(void) {
    for (uint32_t *s = _data_load, *d = _data_start; d < _data_end;) *d++ = *s++;
    for (uint32_t *d = _bss_start; d < _bss_end;) *d++ = 0;
    /* CPACR: full access to CP10 and CP11 (the FPU), then synchronise */
    *(volatile uint32_t *)0xE000ED88 |= 0xFu << 20;
    __asm volatile("dsb\n\tisb" ::: "memory");
    semihosting_exit(main() == 0);
}

void fault_handler(void) {
    semihosting_write0("fault handler: the firmware faulted\n");
    semihosting_exit(0);
}
