/**
 * @file stm32f405_regs.h
 * @brief The few STM32F405 / Cortex-M4 register addresses and bits this port uses.
 *
 * Addresses and bit positions are taken from the STM32F405/415 reference manual RM0090
 * (register names as in its memory map and register description chapters) and, for core
 * registers (SCB, NVIC, DWT), from the ARMv7-M architecture reference manual. No vendor header
 * is used. Access goes through stm32_reg_*() only (one place for the integer-to-pointer cast).
 */
#ifndef STM32F405_REGS_H
#define STM32F405_REGS_H

#include <stdint.h>

#include "stm32f405_core.h" /* stm32_reg_*(), the NVIC, the handlers the startup file refers to */

/* ---- base addresses (RM0090 memory map) ---- */
#define STM32_TIM2_BASE   (0x40000000U) /**< APB1 */
#define STM32_USART2_BASE (0x40004400U) /**< APB1 */
#define STM32_PWR_BASE    (0x40007000U) /**< APB1 */
#define STM32_DAC_BASE    (0x40007400U) /**< APB1 */
#define STM32_ADC1_BASE   (0x40012000U) /**< APB2 */
#define STM32_ADC_COMMON  (0x40012300U) /**< APB2, common registers of ADC1..3 */
#define STM32_GPIOA_BASE  (0x40020000U) /**< AHB1 */
#define STM32_RCC_BASE    (0x40023800U) /**< AHB1 */
#define STM32_FLASH_BASE  (0x40023C00U) /**< AHB1, flash interface registers */
#define STM32_DMA1_BASE   (0x40026000U) /**< AHB1 */

/* ---- RCC (RM0090 section "Reset and clock control") ---- */
#define RCC_CR         (STM32_RCC_BASE + 0x00U)
#define RCC_PLLCFGR    (STM32_RCC_BASE + 0x04U)
#define RCC_CFGR       (STM32_RCC_BASE + 0x08U)
#define RCC_AHB1ENR    (STM32_RCC_BASE + 0x30U)
#define RCC_APB1ENR    (STM32_RCC_BASE + 0x40U)
#define RCC_APB2ENR    (STM32_RCC_BASE + 0x44U)
#define RCC_CR_HSION        ((uint32_t)1U << 0U)
#define RCC_CR_HSIRDY       ((uint32_t)1U << 1U)
#define RCC_CR_PLLON        ((uint32_t)1U << 24U)
#define RCC_CR_PLLRDY       ((uint32_t)1U << 25U)
#define RCC_PLLCFGR_PLLM_POS (0U)   /**< PLLM[5:0] input divider */
#define RCC_PLLCFGR_PLLN_POS (6U)   /**< PLLN[14:6] VCO multiplier */
#define RCC_PLLCFGR_PLLP_POS (16U)  /**< PLLP[17:16]: 0 = /2 */
#define RCC_PLLCFGR_PLLQ_POS (24U)  /**< PLLQ[27:24] USB/SDIO divider */
#define RCC_CFGR_SW_MASK     ((uint32_t)3U << 0U)
#define RCC_CFGR_SW_PLL      ((uint32_t)2U << 0U)
#define RCC_CFGR_SWS_MASK    ((uint32_t)3U << 2U)
#define RCC_CFGR_SWS_PLL     ((uint32_t)2U << 2U)
#define RCC_CFGR_PPRE1_DIV4  ((uint32_t)5U << 10U) /**< APB1 = HCLK / 4 */
#define RCC_CFGR_PPRE2_DIV2  ((uint32_t)4U << 13U) /**< APB2 = HCLK / 2 */
#define RCC_CFGR_PRE_MASK    (((uint32_t)0xFU << 4U) | ((uint32_t)7U << 10U) | ((uint32_t)7U << 13U)) /**< HPRE, PPRE1, PPRE2 */
#define RCC_AHB1ENR_GPIOAEN  ((uint32_t)1U << 0U)
#define RCC_AHB1ENR_DMA1EN   ((uint32_t)1U << 21U)
#define RCC_APB1ENR_TIM2EN   ((uint32_t)1U << 0U)
#define RCC_APB1ENR_USART2EN ((uint32_t)1U << 17U)
#define RCC_APB1ENR_PWREN    ((uint32_t)1U << 28U)
#define RCC_APB1ENR_DACEN    ((uint32_t)1U << 29U)
#define RCC_APB2ENR_ADC1EN   ((uint32_t)1U << 8U)

/* ---- PWR ---- */
#define PWR_CR         (STM32_PWR_BASE + 0x00U)
#define PWR_CR_VOS     ((uint32_t)1U << 14U) /**< regulator scale 1 (needed for 168 MHz) */

/* ---- Flash interface ---- */
#define FLASH_ACR          (STM32_FLASH_BASE + 0x00U)
#define FLASH_ACR_LATENCY_5WS ((uint32_t)5U << 0U) /**< 5 wait states: 150..168 MHz at 2.7..3.6 V */
#define FLASH_ACR_PRFTEN   ((uint32_t)1U << 8U)
#define FLASH_ACR_ICEN     ((uint32_t)1U << 9U)
#define FLASH_ACR_DCEN     ((uint32_t)1U << 10U)

/* ---- GPIOA ---- */
#define GPIOA_MODER    (STM32_GPIOA_BASE + 0x00U)
#define GPIOA_OTYPER   (STM32_GPIOA_BASE + 0x04U)
#define GPIOA_BSRR     (STM32_GPIOA_BASE + 0x18U)
#define GPIOA_AFRL     (STM32_GPIOA_BASE + 0x20U)
#define GPIOA_MODER_PA0_ANALOG ((uint32_t)3U << 0U)   /**< PA0 = ADC123_IN0, position sensor */
#define GPIOA_MODER_PA2_MASK   ((uint32_t)3U << 4U)
#define GPIOA_MODER_PA2_AF     ((uint32_t)2U << 4U)   /**< PA2 = USART2_TX, telemetry */
#define GPIOA_AFRL_PA2_MASK    ((uint32_t)0xFU << 8U)
#define GPIOA_AFRL_PA2_AF7     ((uint32_t)7U << 8U)   /**< AF7 = USART1..3 */
#define GPIOA_MODER_PA4_ANALOG ((uint32_t)3U << 8U)   /**< PA4 = DAC_OUT1, valve setpoint */
#define GPIOA_MODER_PA8_MASK   ((uint32_t)3U << 16U)
#define GPIOA_MODER_PA8_OUTPUT ((uint32_t)1U << 16U)  /**< PA8 = valve enable, push-pull output */
#define GPIOA_OTYPER_PA8       ((uint32_t)1U << 8U)
#define GPIOA_BSRR_PA8_SET     ((uint32_t)1U << 8U)
#define GPIOA_BSRR_PA8_RESET   ((uint32_t)1U << 24U)

/* ---- TIM2 (32-bit general-purpose timer) ---- */
#define TIM2_CR1       (STM32_TIM2_BASE + 0x00U)
#define TIM2_DIER      (STM32_TIM2_BASE + 0x0CU)
#define TIM2_SR        (STM32_TIM2_BASE + 0x10U)
#define TIM2_EGR       (STM32_TIM2_BASE + 0x14U)
#define TIM2_CNT       (STM32_TIM2_BASE + 0x24U)
#define TIM2_PSC       (STM32_TIM2_BASE + 0x28U)
#define TIM2_ARR       (STM32_TIM2_BASE + 0x2CU)
#define TIM_CR1_CEN    ((uint32_t)1U << 0U)
#define TIM_CR1_ARPE   ((uint32_t)1U << 7U)
#define TIM_DIER_UIE   ((uint32_t)1U << 0U)
#define TIM_SR_UIF     ((uint32_t)1U << 0U)  /**< rc_w0: write 0 clears, 1 has no effect */
#define TIM_EGR_UG     ((uint32_t)1U << 0U)
#define TIM2_IRQN      (28U)        /**< TIM2 global interrupt position in the vector table */

/* ---- ADC1 ---- */
#define ADC1_SR        (STM32_ADC1_BASE + 0x00U)
#define ADC1_CR1       (STM32_ADC1_BASE + 0x04U)
#define ADC1_CR2       (STM32_ADC1_BASE + 0x08U)
#define ADC1_SMPR2     (STM32_ADC1_BASE + 0x10U)
#define ADC1_SQR1      (STM32_ADC1_BASE + 0x2CU)
#define ADC1_SQR3      (STM32_ADC1_BASE + 0x34U)
#define ADC1_DR        (STM32_ADC1_BASE + 0x4CU)
#define ADC_CCR        (STM32_ADC_COMMON + 0x04U)
#define ADC_SR_EOC     ((uint32_t)1U << 1U)
#define ADC_CR2_ADON   ((uint32_t)1U << 0U)
#define ADC_CR2_ALIGN  ((uint32_t)1U << 11U)  /**< left-aligned data */
#define ADC_CR2_SWSTART ((uint32_t)1U << 30U)
#define ADC_SMPR2_SMP0_56 ((uint32_t)3U << 0U) /**< channel 0 sample time 56 cycles */
#define ADC_CCR_ADCPRE_DIV4 ((uint32_t)1U << 16U) /**< ADCCLK = PCLK2 / 4 = 21 MHz */

/* ---- DAC ---- */
#define DAC_CR         (STM32_DAC_BASE + 0x00U)
#define DAC_DHR12R1    (STM32_DAC_BASE + 0x08U)
#define DAC_CR_EN1     ((uint32_t)1U << 0U)
#define DAC_DHR12_MASK (0x0FFFU)

/* ---- USART2 (telemetry, transmit only) ---- */
#define USART2_DR      (STM32_USART2_BASE + 0x04U)
#define USART2_BRR     (STM32_USART2_BASE + 0x08U)
#define USART2_CR1     (STM32_USART2_BASE + 0x0CU)
#define USART2_CR2     (STM32_USART2_BASE + 0x10U)
#define USART2_CR3     (STM32_USART2_BASE + 0x14U)
#define USART_CR1_TE    ((uint32_t)1U << 3U)
#define USART_CR1_UE    ((uint32_t)1U << 13U)
#define USART_CR1_OVER8 ((uint32_t)1U << 15U)  /**< oversampling by 8 (M = 0: 8 data bits, PCE = 0: no parity) */
#define USART_CR3_DMAT  ((uint32_t)1U << 7U)   /**< TXE requests a DMA transfer */
#define USART_BRR_MANTISSA_POS (4U)            /**< DIV_Mantissa[15:4]; with OVER8 DIV_Fraction[2:0] in eighths */
#define USART_BRR_FRACTION8_MASK ((uint32_t)7U)

/* ---- DMA1 stream 6 (channel 4 = USART2_TX, RM0090 "DMA1 request mapping") ---- */
#define DMA1_HIFCR     (STM32_DMA1_BASE + 0x0CU)
#define DMA1_S6CR      (STM32_DMA1_BASE + 0x10U + (0x18U * 6U))
#define DMA1_S6NDTR    (STM32_DMA1_BASE + 0x14U + (0x18U * 6U))
#define DMA1_S6PAR     (STM32_DMA1_BASE + 0x18U + (0x18U * 6U))
#define DMA1_S6M0AR    (STM32_DMA1_BASE + 0x1CU + (0x18U * 6U))
#define DMA1_S6FCR     (STM32_DMA1_BASE + 0x24U + (0x18U * 6U))
#define DMA_SXCR_EN        ((uint32_t)1U << 0U)  /**< cleared by hardware at the end of the transfer */
#define DMA_SXCR_DIR_M2P   ((uint32_t)1U << 6U)  /**< DIR[7:6] = 01: memory to peripheral */
#define DMA_SXCR_MINC      ((uint32_t)1U << 10U) /**< PSIZE = MSIZE = 00: bytes; PINC = 0 */
#define DMA_SXCR_CHSEL_4   ((uint32_t)4U << 25U) /**< CHSEL[27:25] */
#define DMA_SXFCR_DIRECT   ((uint32_t)0x21U)     /**< reset value: direct mode (DMDIS = 0), no FIFO */
#define DMA_HIFCR_S6_ALL   (((uint32_t)1U << 16U) | ((uint32_t)0xFU << 18U)) /**< CFEIF6, CDMEIF6, CTEIF6, CHTIF6, CTCIF6 */

/* ---- Cortex-M4 core ---- */
#define SCB_CPACR      (0xE000ED88U) /**< coprocessor access control */
#define SCB_CPACR_CP10_CP11_FULL ((uint32_t)0xFU << 20U)
#define DEMCR          (0xE000EDFCU)
#define DEMCR_TRCENA   ((uint32_t)1U << 24U)
#define DWT_CTRL       (0xE0001000U)
#define DWT_CYCCNT     (0xE0001004U)
#define DWT_CTRL_CYCCNTENA ((uint32_t)1U << 0U)

#endif /* STM32F405_REGS_H */
