/* Floating-point rules of every fdsc C source: no contraction of a*b+c into an FMA.
 *
 * The C cores mirror the Python cores operation by operation and are tested bit for bit against them;
 * a fused multiply-add rounds once where Python rounds twice. Importers compile the FMU sources with their
 * own flags, so the rule is stated in the source, not only on the command line (-ffp-contract=off).
 * Include this header first in every .c file.
 */
#ifndef FDSC_FP_H
#define FDSC_FP_H

#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
#if defined(_MSC_VER)
#pragma fp_contract(off)
#elif !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#endif
