/**
 * @file hal_stm32f405.c
 * @brief Register-level STM32F405 port of hal.h.
 *
 * Resources: HSI 16 MHz -> PLL 168 MHz core (APB1 42 MHz, timers on APB1 84 MHz, APB2 84 MHz);
 * TIM2 update interrupt at the sample rate; ADC1 channel 0 (PA0) single software-started
 * conversion, 12-bit left-aligned (16-bit scaled result); DAC channel 1 (PA4) 12-bit right
 * aligned, buffered, no trigger; valve enable on PA8 (push-pull, high = enabled); DWT cycle
 * counter for execution-time measurement; telemetry on USART2 TX (PA2, AF7) at 500000 baud 8N1,
 * one frame per call sent by DMA1 stream 6 channel 4 from a static buffer. If the PLL does not
 * lock the core stays on HSI and the clock values used for the timer, the baud rate and
 * hal_cycles_per_second() follow.
 */
#include "hal.h"

#include <stddef.h>

#include "stm32f405_regs.h"
#include "telemetry.h"

#define HAL_HSI_HZ            (16000000U)
#define HAL_PLL_CORE_HZ       (168000000U)
#define HAL_PLL_M             ((uint32_t)16U)  /**< 16 MHz / 16 = 1 MHz VCO input */
#define HAL_PLL_N             ((uint32_t)336U) /**< 336 MHz VCO */
#define HAL_PLL_Q             ((uint32_t)7U)   /**< 48 MHz USB clock */
#define HAL_CLOCK_WAIT_LOOPS  (100000U) /**< bound on PLL lock / switch polling */
#define HAL_ADC_WAIT_LOOPS    (2000U)   /**< bound on end-of-conversion polling (~12 us) */
#define HAL_ADC_STAB_LOOPS    (1000U)   /**< ADC power-up stabilisation delay */
#define HAL_TIM2_IRQ_PRIORITY ((uint32_t)0x10U)   /**< priority 1 of 0..15 (upper 4 bits used) */
/* 500000 baud: a frame (18 bytes, 10 bits each) takes 360 us, 36 % of a 1 kHz period (up to 2777
   frames/s before one is dropped), and both PCLK1 values divide it exactly (42 MHz / 84 eighths,
   HSI fallback 4 MHz / 8 eighths with OVER8), where 460800 would be 3.5 % off on the fallback */
#define HAL_TELEMETRY_BAUD    (500000U)
#define HAL_DMA_WAIT_LOOPS    (1000U)   /**< bound on the stream's disable at init */

static uint32_t      s_core_hz = HAL_HSI_HZ;
static uint32_t      s_tim_hz = HAL_HSI_HZ;
static uint32_t      s_pclk1_hz = HAL_HSI_HZ / 4U;
static hal_tick_fn_t s_tick_fn = NULL;
/* what the stream reads while the frame leaves; written only while the stream is disabled */
static volatile uint8_t s_telemetry_frame[TELEMETRY_FRAME_SIZE];

static void hal_clock_init(void)
{
    bool ok = false;

    stm32_reg_modify(RCC_CR, 0U, RCC_CR_HSION);
    (void)stm32_wait_bits(RCC_CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY, HAL_CLOCK_WAIT_LOOPS);

    stm32_reg_modify(RCC_APB1ENR, 0U, RCC_APB1ENR_PWREN);
    stm32_reg_modify(PWR_CR, 0U, PWR_CR_VOS);
    stm32_reg_write(FLASH_ACR, FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN);

    /* PLL source HSI (PLLSRC = 0), P = /2 (field 0) */
    stm32_reg_write(RCC_PLLCFGR, (HAL_PLL_M << RCC_PLLCFGR_PLLM_POS) | (HAL_PLL_N << RCC_PLLCFGR_PLLN_POS) |
                                 ((uint32_t)0U << RCC_PLLCFGR_PLLP_POS) | (HAL_PLL_Q << RCC_PLLCFGR_PLLQ_POS));
    stm32_reg_modify(RCC_CFGR, RCC_CFGR_PRE_MASK, RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2);
    stm32_reg_modify(RCC_CR, 0U, RCC_CR_PLLON);
    if (stm32_wait_bits(RCC_CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY, HAL_CLOCK_WAIT_LOOPS)) {
        stm32_reg_modify(RCC_CFGR, RCC_CFGR_SW_MASK, RCC_CFGR_SW_PLL);
        ok = stm32_wait_bits(RCC_CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLL, HAL_CLOCK_WAIT_LOOPS);
    }
    if (ok) {
        s_core_hz = HAL_PLL_CORE_HZ;
    } else {
        s_core_hz = HAL_HSI_HZ;
    }
    /* APB1 prescaler is /4 (not 1), so the APB1 timer clock is twice PCLK1 = core / 2 */
    s_tim_hz = s_core_hz / 2U;
    s_pclk1_hz = s_core_hz / 4U;
}

static void hal_gpio_init(void)
{
    stm32_reg_modify(RCC_AHB1ENR, 0U, RCC_AHB1ENR_GPIOAEN);
    (void)stm32_reg_read(RCC_AHB1ENR); /* let the clock enable take effect */
    stm32_reg_write(GPIOA_BSRR, GPIOA_BSRR_PA8_RESET); /* valve disabled first */
    stm32_reg_modify(GPIOA_OTYPER, GPIOA_OTYPER_PA8, 0U);
    stm32_reg_modify(GPIOA_MODER, GPIOA_MODER_PA0_ANALOG | GPIOA_MODER_PA4_ANALOG | GPIOA_MODER_PA8_MASK,
                     GPIOA_MODER_PA0_ANALOG | GPIOA_MODER_PA4_ANALOG | GPIOA_MODER_PA8_OUTPUT);
}

static void hal_adc_init(void)
{
    uint32_t i = 0U;
    stm32_reg_modify(RCC_APB2ENR, 0U, RCC_APB2ENR_ADC1EN);
    (void)stm32_reg_read(RCC_APB2ENR);
    stm32_reg_write(ADC_CCR, ADC_CCR_ADCPRE_DIV4);
    stm32_reg_write(ADC1_CR1, 0U);                     /* 12-bit, no scan, no interrupts */
    stm32_reg_write(ADC1_SMPR2, ADC_SMPR2_SMP0_56);
    stm32_reg_write(ADC1_SQR1, 0U);                    /* one conversion */
    stm32_reg_write(ADC1_SQR3, 0U);                    /* first conversion: channel 0 */
    stm32_reg_write(ADC1_CR2, ADC_CR2_ALIGN | ADC_CR2_ADON);
    for (i = 0U; i < HAL_ADC_STAB_LOOPS; i++) {
        (void)stm32_reg_read(ADC1_SR);                 /* stabilisation time after ADON */
    }
}

static void hal_dac_init(void)
{
    stm32_reg_modify(RCC_APB1ENR, 0U, RCC_APB1ENR_DACEN);
    (void)stm32_reg_read(RCC_APB1ENR);
    stm32_reg_write(DAC_DHR12R1, 0U);
    stm32_reg_write(DAC_CR, DAC_CR_EN1);               /* buffer on, no trigger */
}

/** USART_BRR for the telemetry baud rate with OVER8 = 1: USARTDIV = PCLK1 / (8 baud), rounded to eighths. */
static uint32_t hal_telemetry_brr(uint32_t pclk_hz)
{
    const uint32_t eighths = (pclk_hz + (HAL_TELEMETRY_BAUD / 2U)) / HAL_TELEMETRY_BAUD;
    return ((eighths >> 3U) << USART_BRR_MANTISSA_POS) | (eighths & USART_BRR_FRACTION8_MASK);
}

/** The frame buffer's address for the stream's memory address register. */
static uint32_t hal_telemetry_buffer_addr(void)
{
    /* MISRA 11.4 deviation (misra/deviations.md): the DMA takes the buffer's address as a word */
    const uintptr_t a = (uintptr_t)s_telemetry_frame;
    return (uint32_t)a;
}

static void hal_telemetry_init(void)
{
    stm32_reg_modify(RCC_AHB1ENR, 0U, RCC_AHB1ENR_DMA1EN);
    stm32_reg_modify(RCC_APB1ENR, 0U, RCC_APB1ENR_USART2EN);
    (void)stm32_reg_read(RCC_APB1ENR);
    /* 8 data bits, no parity (CR1 M = PCE = 0), 1 stop bit (CR2 STOP = 00), transmit only.
       OVER8: the fallback's 4 MHz is only 8 clocks per bit; it costs receive noise margin only */
    stm32_reg_write(USART2_CR1, USART_CR1_OVER8);
    stm32_reg_write(USART2_CR2, 0U);
    stm32_reg_write(USART2_CR3, USART_CR3_DMAT);
    stm32_reg_write(USART2_BRR, hal_telemetry_brr(s_pclk1_hz));
    stm32_reg_write(USART2_CR1, USART_CR1_OVER8 | USART_CR1_UE | USART_CR1_TE); /* TE: idle line */
    /* the pin follows the enabled transmitter, so the line goes straight to idle high */
    stm32_reg_modify(GPIOA_AFRL, GPIOA_AFRL_PA2_MASK, GPIOA_AFRL_PA2_AF7);
    stm32_reg_modify(GPIOA_MODER, GPIOA_MODER_PA2_MASK, GPIOA_MODER_PA2_AF);
    /* the stream's fixed part; each frame only sets NDTR and EN */
    stm32_reg_write(DMA1_S6CR, 0U);
    (void)stm32_wait_bits(DMA1_S6CR, DMA_SXCR_EN, 0U, HAL_DMA_WAIT_LOOPS);
    stm32_reg_write(DMA1_S6PAR, USART2_DR);
    stm32_reg_write(DMA1_S6M0AR, hal_telemetry_buffer_addr());
    stm32_reg_write(DMA1_S6FCR, DMA_SXFCR_DIRECT);
    stm32_reg_write(DMA1_S6CR, DMA_SXCR_CHSEL_4 | DMA_SXCR_MINC | DMA_SXCR_DIR_M2P); /* low priority, no interrupt */
}

static void hal_cycle_counter_init(void)
{
    stm32_reg_modify(DEMCR, 0U, DEMCR_TRCENA);
    stm32_reg_write(DWT_CYCCNT, 0U);
    stm32_reg_modify(DWT_CTRL, 0U, DWT_CTRL_CYCCNTENA);
}

void hal_init(void)
{
    hal_clock_init();
    hal_gpio_init();
    hal_dac_init();
    hal_adc_init();
    hal_telemetry_init();
    hal_cycle_counter_init();
}

bool hal_adc_read(uint16_t *counts)
{
    bool ok = false;
    if (counts != NULL) {
        *counts = 0U;
        (void)stm32_reg_read(ADC1_DR); /* reading DR clears a stale EOC */
        stm32_reg_modify(ADC1_CR2, 0U, ADC_CR2_SWSTART);
        if (stm32_wait_bits(ADC1_SR, ADC_SR_EOC, ADC_SR_EOC, HAL_ADC_WAIT_LOOPS)) {
            *counts = (uint16_t)(stm32_reg_read(ADC1_DR) & 0xFFFFU);
            ok = true;
        }
    }
    return ok;
}

void hal_dac_write(uint16_t counts)
{
    stm32_reg_write(DAC_DHR12R1, (uint32_t)counts & DAC_DHR12_MASK);
}

bool hal_telemetry_write(const uint8_t *frame, uint32_t n)
{
    uint32_t i = 0U;
    /* EN reads 0 once the previous frame's last byte is in USART2_DR (hardware clears it at the end
       of the transfer, or on an error), or when the stream never ran */
    const bool idle = (stm32_reg_read(DMA1_S6CR) & DMA_SXCR_EN) == 0U;
    const bool taken = (frame != NULL) && (n == TELEMETRY_FRAME_SIZE) && idle;
    for (i = 0U; taken && (i < TELEMETRY_FRAME_SIZE); i++) {
        s_telemetry_frame[i] = frame[i];
    }
    if (taken) {
        stm32_reg_write(DMA1_HIFCR, DMA_HIFCR_S6_ALL); /* the flags must be clear before EN */
        stm32_reg_write(DMA1_S6NDTR, TELEMETRY_FRAME_SIZE);
        cortex_m_barrier();                             /* the frame is in SRAM before the stream reads it */
        stm32_reg_modify(DMA1_S6CR, 0U, DMA_SXCR_EN);
    }
    return taken;
}

void hal_valve_enable(bool enable)
{
    stm32_reg_write(GPIOA_BSRR, enable ? GPIOA_BSRR_PA8_SET : GPIOA_BSRR_PA8_RESET);
}

void port_emergency_vent(void)
{
    stm32_reg_modify(RCC_APB1ENR, 0U, RCC_APB1ENR_DACEN);
    stm32_reg_write(DAC_DHR12R1, 0U);
    stm32_reg_modify(DAC_CR, 0U, DAC_CR_EN1);
}

uint32_t hal_cycles_now(void)
{
    return stm32_reg_read(DWT_CYCCNT);
}

uint32_t hal_cycles_per_second(void)
{
    return s_core_hz;
}

bool hal_tick_overrun_pending(void)
{
    /* UIF is cleared on ISR entry; set again means the next period already started */
    return (stm32_reg_read(TIM2_SR) & TIM_SR_UIF) != 0U;
}

void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn)
{
    stm32_reg_modify(RCC_APB1ENR, 0U, RCC_APB1ENR_TIM2EN);
    (void)stm32_reg_read(RCC_APB1ENR);
    stm32_reg_write(TIM2_CR1, 0U);
    stm32_reg_write(TIM2_DIER, 0U);
    s_tick_fn = NULL;
    if ((sample_rate_hz != 0U) && (fn != NULL) && (sample_rate_hz < s_tim_hz)) {
        s_tick_fn = fn;
        stm32_reg_write(TIM2_PSC, 0U);
        stm32_reg_write(TIM2_ARR, (s_tim_hz / sample_rate_hz) - 1U);
        stm32_reg_write(TIM2_CNT, 0U);
        stm32_reg_write(TIM2_EGR, TIM_EGR_UG);         /* load PSC/ARR */
        stm32_reg_write(TIM2_SR, 0U);                  /* drop the UIF set by UG */
        cortex_m_nvic_enable(TIM2_IRQN, HAL_TIM2_IRQ_PRIORITY);
        stm32_reg_write(TIM2_DIER, TIM_DIER_UIE);
        stm32_reg_write(TIM2_CR1, TIM_CR1_ARPE | TIM_CR1_CEN);
    }
}

void TIM2_IRQHandler(void)
{
    if ((stm32_reg_read(TIM2_SR) & TIM_SR_UIF) != 0U) {
        stm32_reg_write(TIM2_SR, ~TIM_SR_UIF); /* rc_w0: clears UIF only */
        if (s_tick_fn != NULL) {
            s_tick_fn();
        }
    }
}

/* hal_irq_save_disable, hal_irq_restore, hal_irq_enable, hal_irq_disable and hal_idle are
   implemented in ports/cortex_m/cortex_m_cpu.S (PRIMASK, CPSIE/CPSID and WFI need instructions that C
   cannot express). */
