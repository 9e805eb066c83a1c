/* QEMU mps2-an386 (ARM AN386, Cortex-M4F): FLASH 4M at 0x0, RAM 4M at 0x20000000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(reset_handler)
_stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > FLASH
  .text : { *(.text .text.*) } > FLASH
  .rodata : { *(.rodata .rodata.*) . = ALIGN(8); } > FLASH
  .ARM.exidx : { *(.ARM.exidx .ARM.exidx.* .gnu.linkonce.armexidx.*) } > FLASH
  _data_load = LOADADDR(.data);
  .data : ALIGN(8) { _data_start = .; *(.data .data.*) . = ALIGN(8); _data_end = .; } > RAM AT > FLASH
  .bss (NOLOAD) : ALIGN(8) { _bss_start = .; *(.bss .bss.* COMMON) . = ALIGN(8); _bss_end = .; } > RAM
  /DISCARD/ : { *(.ARM.attributes.discard) }
}
