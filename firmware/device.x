/* The interrupt part of the vector table is `__INTERRUPTS` in src/hw.rs
   (cortex-m-rt's "device" feature); every handler is defined there. */
