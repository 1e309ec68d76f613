/**
 * @file hal_stm32g071.c
 * @brief Register-level STM32G071 (Cortex-M0+) port of hal.h, written from RM0444.
 *
 * Resources: HSI16 -> PLL (M = 1, N = 8: VCO 128 MHz, R = 2) 64 MHz SYSCLK = HCLK = PCLK, flash
 * 2 wait states; TIM3 (16-bit) update interrupt at the sample rate, counting at 1 MHz
 * (PSC = core / 1 MHz - 1, ARR = 1 MHz / rate - 1: 16 Hz .. 500 kHz); TIM2 (32-bit)
 * free-running at the core clock as the cycle counter (the Cortex-M0+ has no DWT_CYCCNT);
 * ADC channel 0 (PA0) single software-started conversion, 12 bit left aligned (16-bit scaled
 * result), ADC clock PCLK/2, after the voltage regulator start-up and a calibration; DAC1
 * channel 1 (PA4) 12 bit right aligned, normal mode with the output buffer, no trigger; valve
 * enable on PA8 (push-pull, high = enabled); telemetry on USART2 TX (PA2, AF1) at 500000 baud
 * 8N1, one frame per call sent by DMA1 channel 1 (DMAMUX request USART2_TX) from a static
 * buffer. If the PLL does not lock the core stays on HSI16 and the clock values used for the
 * timers, the baud rate and hal_cycles_per_second() follow.
 */
#include "hal.h"

#include <stddef.h>

#include "stm32g071_regs.h"
#include "telemetry.h"

#define HAL_HSI_HZ            (16000000U)
#define HAL_PLL_CORE_HZ       (64000000U)
#define HAL_PLL_M_FIELD       ((uint32_t)0U)  /**< M = 1: 16 MHz VCO input */
#define HAL_PLL_N             ((uint32_t)8U)  /**< VCO 128 MHz */
#define HAL_PLL_R_FIELD       ((uint32_t)1U)  /**< R = 2: 64 MHz */
#define HAL_TICK_COUNT_HZ     (1000000U)      /**< TIM3 counter clock after the prescaler */
#define HAL_CLOCK_WAIT_LOOPS  (100000U)       /**< bound on PLL lock / switch polling */
#define HAL_ADC_WAIT_LOOPS    (4000U)         /**< bound on end-of-conversion polling */
#define HAL_ADC_VREG_LOOPS    (2000U)         /**< > 20 us regulator start-up (t_ADCVREG_STUP) */
#define HAL_ADC_CAL_LOOPS     (20000U)        /**< bound on calibration polling */
#define HAL_TIM3_IRQ_PRIORITY ((uint32_t)0x40U) /**< priority 1 of 0..3 (bits 7:6 used) */
/* 500000 baud: a frame (18 bytes, 10 bits each) takes 360 us, 36 % of a 1 kHz period (up to 2777
   frames/s before one is dropped), and both PCLK values divide it exactly (64 MHz / 128, HSI16
   fallback 16 MHz / 32; 460800 would be 0.8 % off on the fallback) */
#define HAL_TELEMETRY_BAUD    (500000U)

static uint32_t      s_core_hz = HAL_HSI_HZ;
static hal_tick_fn_t s_tick_fn = NULL;
/* what the channel reads while the frame leaves; written only while the channel is idle */
static volatile uint8_t s_telemetry_frame[TELEMETRY_FRAME_SIZE];

static void hal_clock_init(void)
{
    bool ok = false;

    stm32_reg_modify(RCC_CR, 0U, RCC_CR_HSION);
    (void)stm32_wait_bits(RCC_CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY, HAL_CLOCK_WAIT_LOOPS);

    /* voltage range 1 (PWR_CR1.VOS = 01) is the reset value: 64 MHz allowed with 2 wait states;
       the latency must be in effect before the clock is raised */
    stm32_reg_modify(FLASH_ACR, FLASH_ACR_LATENCY_MASK, FLASH_ACR_LATENCY_2WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN);
    if (stm32_wait_bits(FLASH_ACR, FLASH_ACR_LATENCY_MASK, FLASH_ACR_LATENCY_2WS, HAL_CLOCK_WAIT_LOOPS)) {
        stm32_reg_write(RCC_PLLCFGR, RCC_PLLCFGR_PLLSRC_HSI16 | (HAL_PLL_M_FIELD << RCC_PLLCFGR_PLLM_POS) |
                                     (HAL_PLL_N << RCC_PLLCFGR_PLLN_POS) | RCC_PLLCFGR_PLLREN |
                                     (HAL_PLL_R_FIELD << RCC_PLLCFGR_PLLR_POS));
        stm32_reg_modify(RCC_CFGR, RCC_CFGR_PRE_MASK, 0U); /* AHB /1, APB /1 */
        stm32_reg_modify(RCC_CR, 0U, RCC_CR_PLLON);
        if (stm32_wait_bits(RCC_CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY, HAL_CLOCK_WAIT_LOOPS)) {
            stm32_reg_modify(RCC_CFGR, RCC_CFGR_SW_MASK, RCC_CFGR_SW_PLLR);
            ok = stm32_wait_bits(RCC_CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLLR, HAL_CLOCK_WAIT_LOOPS);
        }
    }
    /* APB prescaler 1: the timer clock equals PCLK = HCLK */
    s_core_hz = ok ? HAL_PLL_CORE_HZ : HAL_HSI_HZ;
}

static void hal_gpio_init(void)
{
    stm32_reg_modify(RCC_IOPENR, 0U, RCC_IOPENR_GPIOAEN);
    (void)stm32_reg_read(RCC_IOPENR); /* let the clock enable take effect */
    stm32_reg_write(GPIOA_BSRR, GPIOA_BSRR_PA8_RESET); /* valve disabled first */
    stm32_reg_modify(GPIOA_OTYPER, GPIOA_OTYPER_PA8, 0U);
    stm32_reg_modify(GPIOA_MODER, GPIOA_MODER_PA0_ANALOG | GPIOA_MODER_PA4_ANALOG | GPIOA_MODER_PA8_MASK,
                     GPIOA_MODER_PA0_ANALOG | GPIOA_MODER_PA4_ANALOG | GPIOA_MODER_PA8_OUTPUT);
}

static void hal_adc_init(void)
{
    uint32_t i = 0U;
    stm32_reg_modify(RCC_APBENR2, 0U, RCC_APBENR2_ADCEN);
    (void)stm32_reg_read(RCC_APBENR2);
    /* with ADEN = 0: clock, regulator, calibration, then the configuration */
    stm32_reg_write(ADC_CFGR2, ADC_CFGR2_CKMODE_PCLK_DIV2);
    stm32_reg_modify(ADC_CR, 0U, ADC_CR_ADVREGEN);
    for (i = 0U; i < HAL_ADC_VREG_LOOPS; i++) {
        (void)stm32_reg_read(ADC_ISR); /* regulator start-up time */
    }
    stm32_reg_modify(ADC_CR, 0U, ADC_CR_ADCAL);
    (void)stm32_wait_bits(ADC_CR, ADC_CR_ADCAL, 0U, HAL_ADC_CAL_LOOPS);
    stm32_reg_write(ADC_CFGR1, ADC_CFGR1_ALIGN);       /* 12 bit, single, software start */
    stm32_reg_write(ADC_SMPR, ADC_SMPR_SMP1_160);      /* every channel uses SMP1 (SMPSEL = 0) */
    stm32_reg_write(ADC_ISR, ADC_ISR_CCRDY);           /* rc_w1 */
    stm32_reg_write(ADC_CHSELR, ADC_CHSELR_CH0);
    (void)stm32_wait_bits(ADC_ISR, ADC_ISR_CCRDY, ADC_ISR_CCRDY, HAL_ADC_WAIT_LOOPS);
    stm32_reg_write(ADC_ISR, ADC_ISR_ADRDY);
    stm32_reg_modify(ADC_CR, 0U, ADC_CR_ADEN);         /* >= 2 ADC clocks after ADCAL cleared */
    (void)stm32_wait_bits(ADC_ISR, ADC_ISR_ADRDY, ADC_ISR_ADRDY, HAL_ADC_WAIT_LOOPS);
}

static void hal_dac_init(void)
{
    stm32_reg_modify(RCC_APBENR1, 0U, RCC_APBENR1_DAC1EN);
    (void)stm32_reg_read(RCC_APBENR1);
    stm32_reg_modify(DAC_MCR, DAC_MCR_MODE1_MASK, 0U); /* normal mode, buffer on, to the pin */
    stm32_reg_write(DAC_DHR12R1, 0U);
    stm32_reg_write(DAC_CR, DAC_CR_EN1);               /* no trigger: DHR -> DOR at once */
}

/** The frame buffer's address for the channel's memory address register. */
static uint32_t hal_telemetry_buffer_addr(void)
{
    /* MISRA 11.4 deviation (misra/deviations.md): the DMA takes the buffer's address as a word */
    const uintptr_t a = (uintptr_t)s_telemetry_frame;
    return (uint32_t)a;
}

static void hal_telemetry_init(void)
{
    stm32_reg_modify(RCC_AHBENR, 0U, RCC_AHBENR_DMA1EN);
    stm32_reg_modify(RCC_APBENR1, 0U, RCC_APBENR1_USART2EN);
    (void)stm32_reg_read(RCC_APBENR1);
    /* 8 data bits, no parity, 16x oversampling (CR1 defaults), 1 stop bit (CR2 STOP = 00), transmit
       only; BRR = PCLK / baud (>= 16), PCLK = HCLK (APB prescaler 1) */
    stm32_reg_write(USART2_CR1, 0U);
    stm32_reg_write(USART2_CR2, 0U);
    stm32_reg_write(USART2_CR3, USART_CR3_DMAT);
    stm32_reg_write(USART2_BRR, (s_core_hz + (HAL_TELEMETRY_BAUD / 2U)) / HAL_TELEMETRY_BAUD);
    stm32_reg_write(USART2_CR1, USART_CR1_UE | USART_CR1_TE); /* TE: idle line */
    /* the pin follows the enabled transmitter, so the line goes straight to idle high */
    stm32_reg_modify(GPIOA_AFRL, GPIOA_AFRL_PA2_MASK, GPIOA_AFRL_PA2_AF1);
    stm32_reg_modify(GPIOA_MODER, GPIOA_MODER_PA2_MASK, GPIOA_MODER_PA2_AF);
    /* the channel's fixed part (CPAR/CMAR take writes only while EN = 0); each frame sets CNDTR and EN */
    stm32_reg_write(DMA1_CCR1, 0U);
    stm32_reg_write(DMAMUX_C0CR, DMAMUX_REQ_USART2_TX);
    stm32_reg_write(DMA1_CPAR1, USART2_TDR);
    stm32_reg_write(DMA1_CMAR1, hal_telemetry_buffer_addr());
    stm32_reg_write(DMA1_IFCR, DMA_IFCR_CGIF1);
}

static void hal_cycle_counter_init(void)
{
    stm32_reg_modify(RCC_APBENR1, 0U, RCC_APBENR1_TIM2EN);
    (void)stm32_reg_read(RCC_APBENR1);
    stm32_reg_write(TIM2_CR1, 0U);
    stm32_reg_write(TIM2_PSC, 0U);
    stm32_reg_write(TIM2_ARR, 0xFFFFFFFFU);
    stm32_reg_write(TIM2_EGR, TIM_EGR_UG);
    stm32_reg_write(TIM2_CNT, 0U);
    stm32_reg_write(TIM2_CR1, TIM_CR1_CEN);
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
        (void)stm32_reg_read(ADC_DR); /* reading DR clears a stale EOC */
        stm32_reg_write(ADC_ISR, ADC_ISR_EOC | ADC_ISR_EOS | ADC_ISR_OVR);
        stm32_reg_modify(ADC_CR, 0U, ADC_CR_ADSTART);
        if (stm32_wait_bits(ADC_ISR, ADC_ISR_EOC, ADC_ISR_EOC, HAL_ADC_WAIT_LOOPS)) {
            *counts = (uint16_t)(stm32_reg_read(ADC_DR) & 0xFFFFU);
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
    /* idle: never started (or stopped by a transfer error: EN = 0), or the previous frame's last
       byte is in USART2_TDR (TCIF1; EN stays 1 on this DMA and must be cleared to reload CNDTR) */
    const uint32_t ccr = stm32_reg_read(DMA1_CCR1);
    const uint32_t isr = stm32_reg_read(DMA1_ISR);
    const bool idle = ((ccr & DMA_CCR_EN) == 0U) || ((isr & DMA_ISR_TCIF1) != 0U);
    const bool taken = (frame != NULL) && (n == TELEMETRY_FRAME_SIZE) && idle;
    for (i = 0U; taken && (i < TELEMETRY_FRAME_SIZE); i++) {
        s_telemetry_frame[i] = frame[i];
    }
    if (taken) {
        stm32_reg_write(DMA1_CCR1, 0U);
        stm32_reg_write(DMA1_IFCR, DMA_IFCR_CGIF1);
        stm32_reg_write(DMA1_CNDTR1, TELEMETRY_FRAME_SIZE);
        cortex_m_barrier(); /* the frame is in SRAM before the channel reads it */
        stm32_reg_write(DMA1_CCR1, DMA_CCR_PSIZE_32 | DMA_CCR_MINC | DMA_CCR_DIR | DMA_CCR_EN); /* low priority */
    }
    return taken;
}

void hal_valve_enable(bool enable)
{
    stm32_reg_write(GPIOA_BSRR, enable ? GPIOA_BSRR_PA8_SET : GPIOA_BSRR_PA8_RESET);
}

void port_emergency_vent(void)
{
    stm32_reg_modify(RCC_APBENR1, 0U, RCC_APBENR1_DAC1EN);
    stm32_reg_write(DAC_DHR12R1, 0U);
    stm32_reg_modify(DAC_CR, 0U, DAC_CR_EN1);
}

uint32_t hal_cycles_now(void)
{
    return stm32_reg_read(TIM2_CNT);
}

uint32_t hal_cycles_per_second(void)
{
    return s_core_hz;
}

bool hal_tick_overrun_pending(void)
{
    /* UIF is cleared on ISR entry; set again means the next period already started */
    return (stm32_reg_read(TIM3_SR) & TIM_SR_UIF) != 0U;
}

void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn)
{
    stm32_reg_modify(RCC_APBENR1, 0U, RCC_APBENR1_TIM3EN);
    (void)stm32_reg_read(RCC_APBENR1);
    stm32_reg_write(TIM3_CR1, 0U);
    stm32_reg_write(TIM3_DIER, 0U);
    s_tick_fn = NULL;
    if ((sample_rate_hz != 0U) && (fn != NULL) && (sample_rate_hz <= (HAL_TICK_COUNT_HZ / 2U)) &&
        ((HAL_TICK_COUNT_HZ / sample_rate_hz) <= (TIM3_ARR_MAX + 1U))) {
        s_tick_fn = fn;
        stm32_reg_write(TIM3_PSC, (s_core_hz / HAL_TICK_COUNT_HZ) - 1U);
        stm32_reg_write(TIM3_ARR, (HAL_TICK_COUNT_HZ / sample_rate_hz) - 1U);
        stm32_reg_write(TIM3_CNT, 0U);
        stm32_reg_write(TIM3_EGR, TIM_EGR_UG);         /* load PSC/ARR */
        stm32_reg_write(TIM3_SR, 0U);                  /* drop the UIF set by UG */
        cortex_m_nvic_enable(TIM3_IRQN, HAL_TIM3_IRQ_PRIORITY);
        stm32_reg_write(TIM3_DIER, TIM_DIER_UIE);
        stm32_reg_write(TIM3_CR1, TIM_CR1_ARPE | TIM_CR1_CEN);
    }
}

void TIM3_IRQHandler(void)
{
    if ((stm32_reg_read(TIM3_SR) & TIM_SR_UIF) != 0U) {
        stm32_reg_write(TIM3_SR, ~TIM_SR_UIF); /* rc_w0: clears UIF only */
        if (s_tick_fn != NULL) {
            s_tick_fn();
        }
    }
}

/* hal_irq_save_disable, hal_irq_restore, hal_irq_enable, hal_irq_disable and hal_idle are
   implemented in ports/cortex_m/cortex_m_cpu.S (PRIMASK, CPSIE/CPSID and WFI need instructions that C
   cannot express). */
