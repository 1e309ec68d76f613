/**
 * @file stm32g071_regs.h
 * @brief The few STM32G071 / Cortex-M0+ register addresses and bits this port uses.
 *
 * Addresses and bit positions from the STM32G0x1 reference manual RM0444 (register names as in
 * its memory map and register description chapters: RCC, FLASH, GPIO, TIM2/TIM3, ADC, DAC,
 * USART, DMA, DMAMUX) and,
 * for the core registers (NVIC), from the ARMv6-M architecture reference manual. No vendor
 * header is used. Access goes through stm32_reg_*() only (one place for the integer-to-pointer
 * cast). Not yet checked on silicon: see firmware/README.md.
 */
#ifndef STM32G071_REGS_H
#define STM32G071_REGS_H

#include <stdint.h>

#include "stm32g071_core.h" /* stm32_reg_*(), the NVIC, the handlers the startup file refers to */

/* ---- base addresses (RM0444 memory map, "STM32G0x1 peripheral register boundary addresses") ---- */
#define TIM2_BASE   (0x40000000U)
#define TIM3_BASE   (0x40000400U)
#define USART2_BASE (0x40004400U)
#define DAC_BASE    (0x40007400U)
#define ADC_BASE    (0x40012400U)
#define DMA1_BASE   (0x40020000U) /* AHB */
#define DMAMUX_BASE (0x40020800U)
#define RCC_BASE    (0x40021000U)
#define FLASH_BASE  (0x40022000U)
#define GPIOA_BASE  (0x50000000U) /* IOPORT bus */

/* ---- RCC ("Reset and clock control") ---- */
#define RCC_CR             (RCC_BASE + 0x00U)
#define RCC_CR_HSION       ((uint32_t)1U << 8U)
#define RCC_CR_HSIRDY      ((uint32_t)1U << 10U)
#define RCC_CR_PLLON       ((uint32_t)1U << 24U)
#define RCC_CR_PLLRDY      ((uint32_t)1U << 25U)
#define RCC_CFGR           (RCC_BASE + 0x08U)
#define RCC_CFGR_SW_MASK   ((uint32_t)7U)            /* SW[2:0] */
#define RCC_CFGR_SW_PLLR   ((uint32_t)2U)            /* PLLRCLK */
#define RCC_CFGR_SWS_MASK  ((uint32_t)7U << 3U)      /* SWS[5:3] */
#define RCC_CFGR_SWS_PLLR  ((uint32_t)2U << 3U)
#define RCC_CFGR_PRE_MASK  (((uint32_t)0xFU << 8U) | ((uint32_t)7U << 12U)) /* HPRE[11:8], PPRE[14:12] */
#define RCC_PLLCFGR        (RCC_BASE + 0x0CU)
#define RCC_PLLCFGR_PLLSRC_HSI16 ((uint32_t)2U)      /* PLLSRC[1:0] = 10 */
#define RCC_PLLCFGR_PLLM_POS     (4U)                /* PLLM[6:4]: M = field + 1 */
#define RCC_PLLCFGR_PLLN_POS     (8U)                /* PLLN[14:8]: N = field, 8..86 */
#define RCC_PLLCFGR_PLLREN       ((uint32_t)1U << 28U)
#define RCC_PLLCFGR_PLLR_POS     (29U)               /* PLLR[31:29]: R = field + 1, 2..8 */
#define RCC_IOPENR         (RCC_BASE + 0x34U)
#define RCC_IOPENR_GPIOAEN ((uint32_t)1U << 0U)
#define RCC_AHBENR         (RCC_BASE + 0x38U)
#define RCC_AHBENR_DMA1EN  ((uint32_t)1U << 0U)      /* DMA1 and DMAMUX */
#define RCC_APBENR1        (RCC_BASE + 0x3CU)
#define RCC_APBENR1_TIM2EN ((uint32_t)1U << 0U)
#define RCC_APBENR1_TIM3EN ((uint32_t)1U << 1U)
#define RCC_APBENR1_USART2EN ((uint32_t)1U << 17U)
#define RCC_APBENR1_DAC1EN ((uint32_t)1U << 29U)
#define RCC_APBENR2        (RCC_BASE + 0x40U)
#define RCC_APBENR2_ADCEN  ((uint32_t)1U << 20U)

/* ---- Flash interface (FLASH_ACR) ---- */
#define FLASH_ACR              (FLASH_BASE + 0x00U)
#define FLASH_ACR_LATENCY_MASK ((uint32_t)7U)
#define FLASH_ACR_LATENCY_2WS  ((uint32_t)2U)        /* HCLK <= 64 MHz in voltage range 1 */
#define FLASH_ACR_PRFTEN       ((uint32_t)1U << 8U)
#define FLASH_ACR_ICEN         ((uint32_t)1U << 9U)

/* ---- GPIOA ---- */
#define GPIOA_MODER            (GPIOA_BASE + 0x00U)
#define GPIOA_OTYPER           (GPIOA_BASE + 0x04U)
#define GPIOA_BSRR             (GPIOA_BASE + 0x18U)
#define GPIOA_AFRL             (GPIOA_BASE + 0x20U)
#define GPIOA_MODER_PA0_ANALOG ((uint32_t)3U << 0U)  /* PA0 = ADC_IN0 */
#define GPIOA_MODER_PA2_MASK   ((uint32_t)3U << 4U)
#define GPIOA_MODER_PA2_AF     ((uint32_t)2U << 4U)  /* PA2 = USART2_TX, telemetry */
#define GPIOA_AFRL_PA2_MASK    ((uint32_t)0xFU << 8U)
#define GPIOA_AFRL_PA2_AF1     ((uint32_t)1U << 8U)  /* AF1 on PA2 = USART2_TX */
#define GPIOA_MODER_PA4_ANALOG ((uint32_t)3U << 8U)  /* PA4 = DAC1_OUT1 */
#define GPIOA_MODER_PA8_MASK   ((uint32_t)3U << 16U)
#define GPIOA_MODER_PA8_OUTPUT ((uint32_t)1U << 16U)
#define GPIOA_OTYPER_PA8       ((uint32_t)1U << 8U)
#define GPIOA_BSRR_PA8_SET     ((uint32_t)1U << 8U)
#define GPIOA_BSRR_PA8_RESET   ((uint32_t)1U << 24U)

/* ---- TIM2 (32-bit, free-running cycle counter) and TIM3 (16-bit, sample tick) ---- */
#define TIM_CR1_OFF   (0x00U)
#define TIM_DIER_OFF  (0x0CU)
#define TIM_SR_OFF    (0x10U)
#define TIM_EGR_OFF   (0x14U)
#define TIM_CNT_OFF   (0x24U)
#define TIM_PSC_OFF   (0x28U)
#define TIM_ARR_OFF   (0x2CU)
#define TIM2_CR1      (TIM2_BASE + TIM_CR1_OFF)
#define TIM2_EGR      (TIM2_BASE + TIM_EGR_OFF)
#define TIM2_CNT      (TIM2_BASE + TIM_CNT_OFF)
#define TIM2_PSC      (TIM2_BASE + TIM_PSC_OFF)
#define TIM2_ARR      (TIM2_BASE + TIM_ARR_OFF)
#define TIM3_CR1      (TIM3_BASE + TIM_CR1_OFF)
#define TIM3_DIER     (TIM3_BASE + TIM_DIER_OFF)
#define TIM3_SR       (TIM3_BASE + TIM_SR_OFF)
#define TIM3_EGR      (TIM3_BASE + TIM_EGR_OFF)
#define TIM3_CNT      (TIM3_BASE + TIM_CNT_OFF)
#define TIM3_PSC      (TIM3_BASE + TIM_PSC_OFF)
#define TIM3_ARR      (TIM3_BASE + TIM_ARR_OFF)
#define TIM_CR1_CEN   ((uint32_t)1U << 0U)
#define TIM_CR1_ARPE  ((uint32_t)1U << 7U)
#define TIM_DIER_UIE  ((uint32_t)1U << 0U)
#define TIM_SR_UIF    ((uint32_t)1U << 0U)
#define TIM_EGR_UG    ((uint32_t)1U << 0U)
#define TIM3_ARR_MAX  (0xFFFFU)

/* ---- ADC ---- */
#define ADC_ISR           (ADC_BASE + 0x00U)
#define ADC_CR            (ADC_BASE + 0x08U)
#define ADC_CFGR1         (ADC_BASE + 0x0CU)
#define ADC_CFGR2         (ADC_BASE + 0x10U)
#define ADC_SMPR          (ADC_BASE + 0x14U)
#define ADC_CHSELR        (ADC_BASE + 0x28U)
#define ADC_DR            (ADC_BASE + 0x40U)
#define ADC_ISR_ADRDY     ((uint32_t)1U << 0U)
#define ADC_ISR_EOC       ((uint32_t)1U << 2U)
#define ADC_ISR_EOS       ((uint32_t)1U << 3U)
#define ADC_ISR_OVR       ((uint32_t)1U << 4U)
#define ADC_ISR_CCRDY     ((uint32_t)1U << 13U)
#define ADC_CR_ADEN       ((uint32_t)1U << 0U)
#define ADC_CR_ADSTART    ((uint32_t)1U << 2U)
#define ADC_CR_ADVREGEN   ((uint32_t)1U << 28U)
#define ADC_CR_ADCAL      ((uint32_t)1U << 31U)
#define ADC_CFGR1_ALIGN   ((uint32_t)1U << 5U)       /* left aligned; RES[4:3] = 00: 12 bit */
#define ADC_CFGR2_CKMODE_PCLK_DIV2 ((uint32_t)1U << 30U) /* CKMODE[31:30] = 01 */
#define ADC_SMPR_SMP1_160 ((uint32_t)7U)             /* SMP1[2:0] = 111: 160.5 ADC cycles */
#define ADC_CHSELR_CH0    ((uint32_t)1U << 0U)

/* ---- DAC ---- */
#define DAC_CR            (DAC_BASE + 0x00U)
#define DAC_DHR12R1       (DAC_BASE + 0x08U)
#define DAC_MCR           (DAC_BASE + 0x3CU)
#define DAC_CR_EN1        ((uint32_t)1U << 0U)
#define DAC_MCR_MODE1_MASK ((uint32_t)7U)            /* 000: normal, buffer on, external pin */
#define DAC_DHR12_MASK    (0xFFFU)

/* ---- USART2 (telemetry, transmit only; kernel clock PCLK: RCC_CCIPR USART2SEL = 00 at reset) ---- */
#define USART2_CR1        (USART2_BASE + 0x00U)
#define USART2_CR2        (USART2_BASE + 0x04U)
#define USART2_CR3        (USART2_BASE + 0x08U)
#define USART2_BRR        (USART2_BASE + 0x0CU)
#define USART2_TDR        (USART2_BASE + 0x28U)
#define USART_CR1_UE      ((uint32_t)1U << 0U)
#define USART_CR1_TE      ((uint32_t)1U << 3U)       /* M1:M0 = 00: 8 data bits, PCE = 0, OVER8 = 0, FIFOEN = 0 */
#define USART_CR3_DMAT    ((uint32_t)1U << 7U)

/* ---- DMA1 channel 1, its request from DMAMUX channel 0 ---- */
#define DMA1_ISR          (DMA1_BASE + 0x00U)
#define DMA1_IFCR         (DMA1_BASE + 0x04U)
#define DMA1_CCR1         (DMA1_BASE + 0x08U)
#define DMA1_CNDTR1       (DMA1_BASE + 0x0CU)
#define DMA1_CPAR1        (DMA1_BASE + 0x10U)
#define DMA1_CMAR1        (DMA1_BASE + 0x14U)
#define DMA_ISR_TCIF1     ((uint32_t)1U << 1U)
#define DMA_IFCR_CGIF1    ((uint32_t)1U << 0U)       /* clears GIF1, TCIF1, HTIF1, TEIF1 */
#define DMA_CCR_EN        ((uint32_t)1U << 0U)       /* not cleared at the end of a transfer (only on an error) */
#define DMA_CCR_DIR       ((uint32_t)1U << 4U)       /* read from memory */
#define DMA_CCR_MINC      ((uint32_t)1U << 7U)
#define DMA_CCR_PSIZE_32  ((uint32_t)2U << 8U)       /* MSIZE = 00: a byte read, written zero-extended to TDR */
#define DMAMUX_C0CR       (DMAMUX_BASE + 0x00U)      /* DMAMUX channel 0 feeds DMA1 channel 1 */
#define DMAMUX_REQ_USART2_TX ((uint32_t)53U)         /* DMAREQ_ID[5:0], RM0444 "DMAMUX: assignment of multiplexer inputs" */

/* ---- Cortex-M0+ core (NVIC: cortex_m_nvic_enable(), ARMv6-M priority bits 7:6 used) ---- */
#define TIM3_IRQN         (16U)

#endif /* STM32G071_REGS_H */
