/* ARM semihosting trap (kept out of C sources: MISRA Dir 4.3).
   uint32_t pil_semihost_call(uint32_t op, uint32_t arg): r0 = operation, r1 = argument
   block (or value); result in r0. BKPT 0xAB is the M-profile semihosting instruction. */
    .syntax unified
    .thumb
    .global pil_semihost_call
    .type   pil_semihost_call, %function
    .section .text.pil_semihost_call, "ax", %progbits
pil_semihost_call:
    bkpt    0xAB
    bx      lr
    .size   pil_semihost_call, . - pil_semihost_call
