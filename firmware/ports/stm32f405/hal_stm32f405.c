/**
 * @file hal_stm32f405.c
 * @brief Register-level STM32F405 port of hal.h.
 *
 * Resources: HSI 16 MHz -> PLL 168 MHz core (APB1 42 MHz, timers on APB1 84 MHz, APB2 84 MHz);
 * TIM2 update interrupt at the sample rate; ADC1 channel 0 (PA0) single software-started
 * conversion, 12-bit left-aligned (16-bit scaled result); DAC channel 1 (PA4) 12-bit right
 * aligned, buffered, no trigger; valve enable on PA8 (push-pull, high = enabled); DWT cycle
 * counter for execution-time measurement. If the PLL does not lock the core stays on HSI and
 * the clock values used for the timer and hal_cycles_per_second() follow.
 */
#include "hal.h"

#include <stddef.h>

#include "stm32f405_regs.h"

#define HAL_HSI_HZ            (16000000U)
#define HAL_PLL_CORE_HZ       (168000000U)
#define HAL_PLL_M             ((uint32_t)16U)  /**< 16 MHz / 16 = 1 MHz VCO input */
#define HAL_PLL_N             ((uint32_t)336U) /**< 336 MHz VCO */
#define HAL_PLL_Q             ((uint32_t)7U)   /**< 48 MHz USB clock */
#define HAL_CLOCK_WAIT_LOOPS  (100000U) /**< bound on PLL lock / switch polling */
#define HAL_ADC_WAIT_LOOPS    (2000U)   /**< bound on end-of-conversion polling (~12 us) */
#define HAL_ADC_STAB_LOOPS    (1000U)   /**< ADC power-up stabilisation delay */
#define HAL_TIM2_IRQ_PRIORITY ((uint32_t)0x10U)   /**< priority 1 of 0..15 (upper 4 bits used) */

static uint32_t      s_core_hz = HAL_HSI_HZ;
static uint32_t      s_tim_hz = HAL_HSI_HZ;
static hal_tick_fn_t s_tick_fn = NULL;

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
