// What the code asks of the CPU, in one place, with a portable fallback (CMake option
// LESSON_PORTABLE, on by itself off x86): per-CPU clones of the learners' elementwise loops,
// the spin-wait hint, and flushing denormal floats on the calling thread.
#pragma once

#include <cstdint>

#if !LESSON_PORTABLE && (defined(__x86_64__) || defined(__i386__))
#include <immintrin.h>
// The loop is compiled for AVX2+FMA (and AVX-512 for _V4) besides the baseline; the loader
// picks the best the CPU has. Elementwise loops only: the clones give the same bits.
#define LESSON_CLONES __attribute__((target_clones("avx2,fma", "default")))
#define LESSON_CLONES_V4 __attribute__((target_clones("arch=x86-64-v4", "avx2,fma", "default")))
#define LESSON_X86 1
#else
#define LESSON_CLONES
#define LESSON_CLONES_V4
#define LESSON_X86 0
#endif

namespace lesson {

// A busy-wait loop's pause between looks.
inline void cpu_relax() {
#if LESSON_X86
  _mm_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// Denormals flushed to zero on this thread (the FP control register is per thread).
inline void flush_denormals_this_thread() {
#if LESSON_X86
  _mm_setcsr(_mm_getcsr() | 0x8040);  // FTZ | DAZ
#elif defined(__aarch64__)
  uint64_t fpcr;
  asm volatile("mrs %0, fpcr" : "=r"(fpcr));
  asm volatile("msr fpcr, %0" : : "r"(fpcr | (uint64_t{1} << 24)));  // FZ
#endif
}

}  // namespace lesson
