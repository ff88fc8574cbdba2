// Fused gather-multiply-scatter kernels of a sparse convolution on the CPU (float32).
//
// Built and loaded by cornerpoint3d/models/ops/fused_sparse_conv.py (g++ -O3
// -march=native, plain C ABI, called through ctypes); see that module for why.
//
// A convolution's rulebook is a list of pairs (input row, output row) grouped by
// kernel offset: offset k's pairs are p in [start[k], start[k+1]). With A input and
// B output channels:
//   pair_product:  out[rows_b[p]] += a[rows_a[p]] @ w[k]      (w: K x A x B)
//     - the forward pass: a = x, rows_a = input rows, rows_b = output rows;
//     - the input gradient: a = dout, the rows swapped, w the transposed kernel;
//   weight_grad:   dw[k] += x[rows_in[p]]^T dout[rows_out[p]]  (dw: K x A x B).
// Each call runs on one thread, pairs in list order: the same result on every run.
// The channel counts are template constants for the sizes the recipes use, so the
// accumulators live in vector registers; other sizes take the generic loop.
//
// Also here: the same product in bfloat16 on AMX tiles where no gradient is needed
// (cp3d_pair_product_bf16), the rulebooks themselves (cp3d_rulebook, further down), and the
// inference BatchNorm + residual + ReLU that ends a layer (cp3d_batchnorm_act, models/ops/batchnorm_act.py).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

namespace {

// Explicit short vectors (GCC/Clang vector extensions): left alone, the compiler
// vectorises across pairs with gathers, which is several times slower.
typedef float v8 __attribute__((vector_size(32)));
typedef float v4 __attribute__((vector_size(16)));
typedef float v16 __attribute__((vector_size(64)));

// Vector registers the kernels plan with: AVX-512 has 32 (and 16-lane rows), AVX2 16.
#ifdef __AVX512F__
constexpr int VECTOR_REGISTERS = 32;
#else
constexpr int VECTOR_REGISTERS = 16;
#endif

template <typename V>
inline V load(const float* p) {
    V v;
    std::memcpy(&v, p, sizeof(V));
    return v;
}

template <typename V>
inline void store(float* p, const V& v) {
    std::memcpy(p, &v, sizeof(V));
}

template <typename V>
inline V splat(float x) {
    return V{} + x;
}

// A row of B floats as vectors V: B must be a multiple of the lanes (8 for v8, 4 for v4).
template <int B, typename V>
struct Row {
    static constexpr int lanes = sizeof(V) / sizeof(float);
    static constexpr int vectors = B / lanes;
    static_assert(B % lanes == 0, "a row must be whole vectors");
};

// Pairs run together per step: each pair's accumulation (over the A input channels, in order)
// is one chain of dependent multiply-adds, so a lone narrow row waits on the multiply-add
// latency; several pairs give the core independent chains. Within one kernel offset no two
// pairs share an output row (a voxel has one neighbour per offset), so the pairs of a step
// never write the same row, and every element's sum runs in the same order as pair by pair.
template <int NV>
constexpr int pairs_per_step() {
    return NV >= 4 ? 1 : (NV >= 2 ? 2 : 4);
}

template <int A, int B, typename V>
void pair_product_fixed(const float* __restrict a, const float* __restrict w, const int32_t* __restrict rows_a,
                        const int32_t* __restrict rows_b, const int64_t* __restrict start, int64_t kernel_volume,
                        float* __restrict out) {
    constexpr int LANES = Row<B, V>::lanes, NV = Row<B, V>::vectors;
    constexpr int P = pairs_per_step<NV>();
    for (int64_t k = 0; k < kernel_volume; ++k) {
        V wk[A][NV];  // offset k's kernel, held (in registers where it fits) across its pairs
        for (int i = 0; i < A; ++i)
            for (int n = 0; n < NV; ++n) wk[i][n] = load<V>(w + (k * A + i) * B + n * LANES);
        int64_t p = start[k];
        const int64_t end = start[k + 1];
        for (; p + P <= end; p += P) {
            const float* __restrict ar[P];
            float* __restrict orow[P];
            V acc[P][NV];
            for (int q = 0; q < P; ++q) {
                ar[q] = a + static_cast<int64_t>(rows_a[p + q]) * A;
                orow[q] = out + static_cast<int64_t>(rows_b[p + q]) * B;
                for (int n = 0; n < NV; ++n) acc[q][n] = load<V>(orow[q] + n * LANES);
            }
            for (int i = 0; i < A; ++i)
                for (int q = 0; q < P; ++q) {
                    const V v = splat<V>(ar[q][i]);
                    for (int n = 0; n < NV; ++n) acc[q][n] += v * wk[i][n];
                }
            for (int q = 0; q < P; ++q)
                for (int n = 0; n < NV; ++n) store<V>(orow[q] + n * LANES, acc[q][n]);
        }
        for (; p < end; ++p) {
            const float* __restrict ar = a + static_cast<int64_t>(rows_a[p]) * A;
            float* __restrict orow = out + static_cast<int64_t>(rows_b[p]) * B;
            V acc[NV];
            for (int n = 0; n < NV; ++n) acc[n] = load<V>(orow + n * LANES);
            for (int i = 0; i < A; ++i) {
                const V v = splat<V>(ar[i]);
                for (int n = 0; n < NV; ++n) acc[n] += v * wk[i][n];
            }
            for (int n = 0; n < NV; ++n) store<V>(orow + n * LANES, acc[n]);
        }
    }
}

void pair_product_any(int A, int B, const float* a, const float* w, const int32_t* rows_a, const int32_t* rows_b,
                      const int64_t* start, int64_t kernel_volume, float* out) {
    for (int64_t k = 0; k < kernel_volume; ++k) {
        const float* wk = w + k * A * B;
        for (int64_t p = start[k]; p < start[k + 1]; ++p) {
            const float* ar = a + static_cast<int64_t>(rows_a[p]) * A;
            float* orow = out + static_cast<int64_t>(rows_b[p]) * B;
            for (int i = 0; i < A; ++i) {
                const float v = ar[i];
                for (int j = 0; j < B; ++j) orow[j] += v * wk[i * B + j];
            }
        }
    }
}

// The most rows of dW_k whose accumulators (rows x nv vectors) fit in registers beside a
// row of g (nv vectors) and a broadcast, that divide a (one register left for the compiler).
constexpr int rows_per_pass(int a, int nv) {
    int best = 1;
    for (int r = 1; r <= a; ++r)
        if (a % r == 0 && r * nv + nv + 1 <= VECTOR_REGISTERS - 1) best = r;
    return best;
}

template <int A, int B, typename V>
void weight_grad_fixed(const float* __restrict x, const float* __restrict g, const int32_t* __restrict rows_in,
                       const int32_t* __restrict rows_out, const int64_t* __restrict start, int64_t kernel_volume,
                       float* __restrict dw) {
    constexpr int LANES = Row<B, V>::lanes, NV = Row<B, V>::vectors;
    // rows of dW_k per pass: as many as keep the accumulators and a row of g in registers
    constexpr int IBF = rows_per_pass(A, NV);
    if constexpr (IBF == A) {
        // the whole dW_k in registers: one pass over the pairs
        for (int64_t k = 0; k < kernel_volume; ++k) {
            float* __restrict dwk = dw + k * A * B;
            V acc[A][NV];
            for (int i = 0; i < A; ++i)
                for (int n = 0; n < NV; ++n) acc[i][n] = load<V>(dwk + i * B + n * LANES);
            for (int64_t p = start[k]; p < start[k + 1]; ++p) {
                const float* __restrict xr = x + static_cast<int64_t>(rows_in[p]) * A;
                const float* __restrict gr = g + static_cast<int64_t>(rows_out[p]) * B;
                V gv[NV];
                for (int n = 0; n < NV; ++n) gv[n] = load<V>(gr + n * LANES);
                for (int i = 0; i < A; ++i) {
                    const V v = splat<V>(xr[i]);
                    for (int n = 0; n < NV; ++n) acc[i][n] += v * gv[n];
                }
            }
            for (int i = 0; i < A; ++i)
                for (int n = 0; n < NV; ++n) store<V>(dwk + i * B + n * LANES, acc[i][n]);
        }
    } else {
        // blocks of pairs copied into contiguous buffers (in L1), then IBF rows of dW_k per pass
        constexpr int PB = 64;
        alignas(32) float xb[PB * A];
        alignas(32) float gb[PB * B];
        for (int64_t k = 0; k < kernel_volume; ++k) {
            float* __restrict dwk = dw + k * A * B;
            for (int64_t p0 = start[k]; p0 < start[k + 1]; p0 += PB) {
                const int np = static_cast<int>(start[k + 1] - p0 < PB ? start[k + 1] - p0 : PB);
                for (int q = 0; q < np; ++q) {
                    std::memcpy(xb + q * A, x + static_cast<int64_t>(rows_in[p0 + q]) * A, A * sizeof(float));
                    std::memcpy(gb + q * B, g + static_cast<int64_t>(rows_out[p0 + q]) * B, B * sizeof(float));
                }
                for (int i0 = 0; i0 < A; i0 += IBF) {
                    V acc[IBF][NV];
                    for (int i = 0; i < IBF; ++i)
                        for (int n = 0; n < NV; ++n) acc[i][n] = load<V>(dwk + (i0 + i) * B + n * LANES);
                    for (int q = 0; q < np; ++q) {
                        V gv[NV];
                        for (int n = 0; n < NV; ++n) gv[n] = load<V>(gb + q * B + n * LANES);
                        for (int i = 0; i < IBF; ++i) {
                            const V v = splat<V>(xb[q * A + i0 + i]);
                            for (int n = 0; n < NV; ++n) acc[i][n] += v * gv[n];
                        }
                    }
                    for (int i = 0; i < IBF; ++i)
                        for (int n = 0; n < NV; ++n) store<V>(dwk + (i0 + i) * B + n * LANES, acc[i][n]);
                }
            }
        }
    }
}

void weight_grad_any(int A, int B, const float* x, const float* g, const int32_t* rows_in, const int32_t* rows_out,
                     const int64_t* start, int64_t kernel_volume, float* dw) {
    for (int64_t k = 0; k < kernel_volume; ++k) {
        float* dwk = dw + k * A * B;
        for (int64_t p = start[k]; p < start[k + 1]; ++p) {
            const float* xr = x + static_cast<int64_t>(rows_in[p]) * A;
            const float* gr = g + static_cast<int64_t>(rows_out[p]) * B;
            for (int i = 0; i < A; ++i) {
                const float v = xr[i];
                for (int j = 0; j < B; ++j) dwk[i * B + j] += v * gr[j];
            }
        }
    }
}

// The elementwise pass of cp3d_batchnorm_act over n = rows x channels floats.
template <bool RESIDUAL, bool RELU>
void batchnorm_act(float* __restrict x, int64_t n, int channels, const float* __restrict alpha,
                   const float* __restrict beta, const float* __restrict residual) {
    for (int64_t r = 0; r < n; r += channels)
        for (int c = 0; c < channels; ++c) {
            float y = std::fma(x[r + c], alpha[c], beta[c]);
            if (RESIDUAL) y = y + residual[r + c];
            if (RELU) y = y < 0.0f ? 0.0f : y;
            x[r + c] = y;
        }
}

}  // namespace

// The (A, B) sizes with fixed-size kernels: every pair of {4, 8, 16, 32, 64} whose
// ratio is at most 4, and 3 -> 8 / 16 (a first layer on x, y, z features): the CPU recipes' layers
// and the paper scale's narrower ones.
#define CP3D_SIZES(X)                                                                          \
    X(3, 8) X(3, 16) X(4, 4) X(4, 8) X(4, 16) X(8, 4) X(8, 8) X(8, 16) X(8, 32) X(16, 4) X(16, 8) X(16, 16)   \
    X(16, 32) X(16, 64) X(32, 8) X(32, 16) X(32, 32) X(32, 64) X(64, 16) X(64, 32) X(64, 64)

// the vector type of a B-channel row: 16 lanes where B and the CPU (AVX-512) allow, else 8, else 4.
// The width changes which elements share an instruction, not the order of any element's sums:
// the results are the same bit for bit.
#ifdef __AVX512F__
#define VEC(b_) std::conditional_t<(b_) % 16 == 0, v16, std::conditional_t<(b_) % 8 == 0, v8, v4>>
#else
#define VEC(b_) std::conditional_t<(b_) % 8 == 0, v8, v4>
#endif

// Runs Kernel::run<A, B> when (A, B) is a listed size; false otherwise.
template <typename Kernel, typename... Args>
bool run_fixed(int A, int B, Args... args) {
#define CP3D_CASE(a_, b_)                                                                      \
    if (A == a_ && B == b_) {                                                                  \
        Kernel::template run<a_, b_>(args...);                                                 \
        return true;                                                                           \
    }
    CP3D_SIZES(CP3D_CASE)
#undef CP3D_CASE
    return false;
}

// ----------------------------------------------------------------------------- bfloat16 products
//
// out[rows_b[p]] += bf16(a[rows_a[p]]) @ bf16(w[k]) on the CPU's AMX tile unit (Sapphire Rapids and
// later): the inputs and the kernel rounded to bfloat16 (to nearest even), the products summed in
// float32. For a frozen first stage, where no gradient is needed (fused_sparse_conv.py,
// bfloat16_products). Per kernel offset, blocks of 16 pairs: their input rows are gathered and
// rounded into one A tile (16 rows x up to 32 channels per tile), multiplied with the offset's
// kernel tiles (up to 32 channels x 16 outputs each) into two float32 C tiles (32 outputs), whose
// rows are then added to the pairs' output rows. A block's 16 pairs have 16 different output rows
// (one neighbour per offset), and the blocks run in list order: the same result on every run.
#if defined(__AMX_TILE__) && defined(__AMX_BF16__) && defined(__AVX512BF16__) && defined(__linux__)
#include <immintrin.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace {

constexpr int kTileRows = 16;   // pairs per block, and rows of every tile
constexpr int kTileBytes = 64;  // bytes per tile row: 32 bfloat16 or 16 float32
constexpr int kChunkIn = 32;    // input channels per A tile
constexpr int kChunkOut = 16;   // output channels per C tile

struct __attribute__((packed)) TileConfig {
    uint8_t palette, start_row;
    uint8_t reserved[14];
    uint16_t colsb[16];
    uint8_t rows[16];
};

// Linux hands out the AMX tile state only to a process that asks for it (once).
bool amx_permitted() {
    static const bool ok = [] {
        constexpr long kArchReqXcompPerm = 0x1023, kXfeatureXtiledata = 18;
        return syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0;
    }();
    return ok;
}

// Masks of the first n lanes (n clamped to the lanes there are).
inline __mmask16 first16(int n) { return static_cast<__mmask16>(n >= 16 ? 0xffffu : n <= 0 ? 0u : (1u << n) - 1); }
inline __mmask32 first32(int n) { return static_cast<__mmask32>(n >= 32 ? 0xffffffffu : n <= 0 ? 0u : (1u << n) - 1); }

inline uint16_t to_bfloat16(float f) {  // round to nearest even (no NaN in a kernel)
    uint32_t x;
    std::memcpy(&x, &f, sizeof x);
    return static_cast<uint16_t>((x + 0x7fffu + ((x >> 16) & 1u)) >> 16);
}

// Tiles: 0, 1 the C tiles of a group of 32 outputs; 2 the A tile of one input chunk; 3, 4 the
// kernel tiles of that chunk and group (held for a whole offset when there is one chunk and one group).
void pair_product_bf16(int A, int B, const float* a, const float* w, const int32_t* rows_a, const int32_t* rows_b,
                       const int64_t* start, int64_t kernel_volume, float* out) {
    const int chunks_in = (A + kChunkIn - 1) / kChunkIn;
    const int width_in = chunks_in == 1 ? (A + 1) / 2 * 2 : chunks_in * kChunkIn;  // bf16 per A row, zero padded
    const int chunks_out = (B + kChunkOut - 1) / kChunkOut;
    const int width_out = chunks_out == 1 ? B : kChunkOut;  // outputs per C tile
    const int chunk_in = chunks_in == 1 ? width_in : kChunkIn;
    const int groups = (chunks_out + 1) / 2;
    // the kernel as tiles [k][chunk_in][chunk_out]: (chunk_in / 2) rows x width_out pairs of bf16
    const int64_t tile = static_cast<int64_t>(chunk_in / 2) * width_out * 2;
    std::vector<uint16_t> wt(static_cast<size_t>(kernel_volume * chunks_in * chunks_out * tile), 0);
    for (int64_t k = 0; k < kernel_volume; ++k)
        for (int i = 0; i < A; ++i) {
            const float* wr = w + (k * A + i) * B;
            uint16_t* chunk = wt.data() + (k * chunks_in + i / chunk_in) * chunks_out * tile;
            const int row = i % chunk_in;
            for (int co = 0, j = 0; co < chunks_out; ++co) {
                uint16_t* dst = chunk + co * tile + (row / 2) * width_out * 2 + (row & 1);
                for (int jj = 0; jj < width_out && j < B; ++jj, ++j) dst[jj * 2] = to_bfloat16(wr[j]);
            }
        }
    TileConfig cfg{};
    cfg.palette = 1;
    for (int t : {0, 1}) cfg.colsb[t] = static_cast<uint16_t>(width_out * 4), cfg.rows[t] = kTileRows;
    cfg.colsb[2] = static_cast<uint16_t>(chunk_in * 2), cfg.rows[2] = kTileRows;
    for (int t : {3, 4})
        cfg.colsb[t] = static_cast<uint16_t>(width_out * 4), cfg.rows[t] = static_cast<uint8_t>(chunk_in / 2);
    _tile_loadconfig(&cfg);
    std::vector<uint16_t> abuf(static_cast<size_t>(kTileRows) * width_in, 0);
    alignas(64) float cbuf[2][kTileRows * kChunkOut];
    const int stride_a = width_in * 2, stride_w = width_out * 4;
    const bool held = chunks_in == 1 && groups == 1;
    auto load_kernel_tiles = [&](int64_t k, int ci, int g) {
        const uint16_t* base = wt.data() + (k * chunks_in + ci) * chunks_out * tile;
        _tile_loadd(3, base + (2 * g) * tile, stride_w);
        if (2 * g + 1 < chunks_out) _tile_loadd(4, base + (2 * g + 1) * tile, stride_w);
    };
    for (int64_t k = 0; k < kernel_volume; ++k) {
        if (held) load_kernel_tiles(k, 0, 0);
        for (int64_t p = start[k]; p < start[k + 1]; p += kTileRows) {
            const int n = static_cast<int>(std::min<int64_t>(kTileRows, start[k + 1] - p));
            for (int q = 0; q < n; ++q) {  // gather and round the block's input rows
                const float* src = a + static_cast<int64_t>(rows_a[p + q]) * A;
                uint16_t* dst = abuf.data() + static_cast<int64_t>(q) * width_in;
                for (int c = 0; c < A; c += 32) {  // 32 channels (zeros past A) -> 32 bfloat16
                    const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_maskz_loadu_ps(first16(A - c - 16), src + c + 16),
                                                           _mm512_maskz_loadu_ps(first16(A - c), src + c));
                    _mm512_mask_storeu_epi16(dst + c, first32(width_in - c), reinterpret_cast<__m512i>(v));
                }
            }
            for (int g = 0; g < groups; ++g) {
                const bool pair_of_tiles = 2 * g + 1 < chunks_out;
                _tile_zero(0);
                if (pair_of_tiles) _tile_zero(1);
                for (int ci = 0; ci < chunks_in; ++ci) {
                    _tile_loadd(2, abuf.data() + ci * chunk_in, stride_a);
                    if (!held) load_kernel_tiles(k, ci, g);
                    _tile_dpbf16ps(0, 2, 3);
                    if (pair_of_tiles) _tile_dpbf16ps(1, 2, 4);
                }
                _tile_stored(0, cbuf[0], kTileBytes);
                if (pair_of_tiles) _tile_stored(1, cbuf[1], kTileBytes);
                for (int q = 0; q < n; ++q) {  // the C rows onto the pairs' output rows
                    float* o = out + static_cast<int64_t>(rows_b[p + q]) * B + g * 2 * kChunkOut;
                    for (int t = 0; t < (pair_of_tiles ? 2 : 1); ++t) {
                        const __mmask16 m = first16(std::min(width_out, B - (2 * g + t) * width_out));
                        float* ot = o + t * width_out;
                        _mm512_mask_storeu_ps(ot, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, ot),
                                                                   _mm512_load_ps(cbuf[t] + q * kChunkOut)));
                    }
                }
            }
        }
    }
    _tile_release();
}

}  // namespace
#define CP3D_BFLOAT16_PRODUCTS 1
#else
#define CP3D_BFLOAT16_PRODUCTS 0
#endif

struct PairProduct {
    template <int A, int B, typename... Args>
    static void run(Args... args) { pair_product_fixed<A, B, VEC(B)>(args...); }
};

struct WeightGrad {
    template <int A, int B, typename... Args>
    static void run(Args... args) { weight_grad_fixed<A, B, VEC(B)>(args...); }
};

extern "C" {

// Each returns 1 when a fixed-size kernel ran, 0 when the generic loop did.
int cp3d_pair_product(int A, int B, const float* a, const float* w, const int32_t* rows_a, const int32_t* rows_b,
                      const int64_t* start, int64_t kernel_volume, float* out) {
    if (run_fixed<PairProduct>(A, B, a, w, rows_a, rows_b, start, kernel_volume, out)) return 1;
    pair_product_any(A, B, a, w, rows_a, rows_b, start, kernel_volume, out);
    return 0;
}

// Whether cp3d_pair_product_bf16 runs here: built with AMX (-march=native on such a CPU) and the tile
// state granted by the kernel.
int cp3d_bfloat16_products() {
#if CP3D_BFLOAT16_PRODUCTS
    return amx_permitted() ? 1 : 0;
#else
    return 0;
#endif
}

// out[rows_b[p]] += bf16(a[rows_a[p]]) @ bf16(w[k]), sums in float32 (see pair_product_bf16);
// returns 0 where cp3d_bfloat16_products() is 0 (then out is untouched).
int cp3d_pair_product_bf16(int A, int B, const float* a, const float* w, const int32_t* rows_a,
                           const int32_t* rows_b, const int64_t* start, int64_t kernel_volume, float* out) {
#if CP3D_BFLOAT16_PRODUCTS
    if (!amx_permitted()) return 0;
    pair_product_bf16(A, B, a, w, rows_a, rows_b, start, kernel_volume, out);
    return 1;
#else
    (void)A, (void)B, (void)a, (void)w, (void)rows_a, (void)rows_b, (void)start, (void)kernel_volume, (void)out;
    return 0;
#endif
}

int cp3d_weight_grad(int A, int B, const float* x, const float* g, const int32_t* rows_in, const int32_t* rows_out,
                     const int64_t* start, int64_t kernel_volume, float* dw) {
    if (run_fixed<WeightGrad>(A, B, x, g, rows_in, rows_out, start, kernel_volume, dw)) return 1;
    weight_grad_any(A, B, x, g, rows_in, rows_out, start, kernel_volume, dw);
    return 0;
}

// An inference BatchNorm, a residual and a ReLU on a convolution's (rows x channels) output, in
// place and in one pass: x = relu(x * alpha + beta (+ residual)), per channel c
//   alpha[c] = weight[c] * (1 / sqrt(var[c] + eps)),  beta[c] = bias[c] - mean[c] * alpha[c],
// with torch's CPU batch_norm roundings (beta and x * alpha + beta as fused multiply-adds), the
// residual added after and relu keeping -0 and NaN as torch.relu does: the same floats as torch's
// three operations (batchnorm_act.py checks that before it uses this). `residual` may be null.
void cp3d_batchnorm_act(float* x, int64_t rows, int channels, const float* weight, const float* bias,
                        const float* mean, const float* var, float eps, const float* residual, int relu) {
    std::vector<float> alpha(channels), beta(channels);
    for (int c = 0; c < channels; ++c) {
        alpha[c] = weight[c] * (1.0f / std::sqrt(var[c] + eps));
        beta[c] = std::fma(-mean[c], alpha[c], bias[c]);
    }
    const int64_t n = rows * channels;
    if (residual && relu)
        batchnorm_act<true, true>(x, n, channels, alpha.data(), beta.data(), residual);
    else if (residual)
        batchnorm_act<true, false>(x, n, channels, alpha.data(), beta.data(), residual);
    else if (relu)
        batchnorm_act<false, true>(x, n, channels, alpha.data(), beta.data(), residual);
    else
        batchnorm_act<false, false>(x, n, channels, alpha.data(), beta.data(), residual);
}

// The kernels' interface version, checked by the loader.
int cp3d_kernels_version() { return 5; }

}  // extern "C"

// ----------------------------------------------------------------------------- rulebook
//
// The pairs of a (submanifold or strided) 3D convolution over voxels (b, z, y, x), in
// spconv's native layout: pairs[0][k][p] input row, pairs[1][k][p] output row of
// offset k's p-th pair (k = (kz * KY + ky) * KX + kx), counts[k] pairs each, -1 past
// them. Input position i and output position o of offset k satisfy, per axis,
// i = o * stride - pad + k * dilation. A submanifold convolution's outputs are its
// inputs; a strided one's are numbered in raster order (b, z, y, x), so that the
// next layers see rows in raster order too.

namespace {

// Open-addressing hash map from a linear voxel index to a row; doubles its capacity
// (a power of two) to stay at most half full.
class RowMap {
  public:
    explicit RowMap(int64_t n) { resize(n); }
    // the row of `key`, or inserts `row` for it (returns `row` then) when absent
    int32_t find_or_insert(int64_t key, int32_t row) {
        int64_t slot = hash(key);
        while (true) {
            if (keys_[slot] == key) return rows_[slot];
            if (keys_[slot] == -1) break;
            slot = (slot + 1) & mask_;
        }
        if (2 * (size_ + 1) > static_cast<int64_t>(keys_.size())) {
            grow();
            return find_or_insert(key, row);
        }
        keys_[slot] = key;
        rows_[slot] = row;
        ++size_;
        return row;
    }
    int32_t find(int64_t key) const {
        int64_t slot = hash(key);
        while (true) {
            if (keys_[slot] == key) return rows_[slot];
            if (keys_[slot] == -1) return -1;
            slot = (slot + 1) & mask_;
        }
    }

  private:
    void resize(int64_t n) {
        int64_t cap = 16;
        while (cap < 2 * n) cap <<= 1;
        keys_.assign(cap, -1);
        rows_.assign(cap, 0);
        mask_ = cap - 1;
        size_ = 0;
    }
    void grow() {
        std::vector<int64_t> keys = std::move(keys_);
        std::vector<int32_t> rows = std::move(rows_);
        resize(static_cast<int64_t>(keys.size()));  // twice the entries' room
        for (size_t s = 0; s < keys.size(); ++s)
            if (keys[s] != -1) find_or_insert(keys[s], rows[s]);
    }
    int64_t hash(int64_t key) const {
        return static_cast<int64_t>((static_cast<uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> 20) & mask_;
    }
    std::vector<int64_t> keys_;
    std::vector<int32_t> rows_;
    int64_t mask_ = 0;
    int64_t size_ = 0;
};

struct Grid {
    int64_t d, h, w;
    int64_t key(int64_t b, int64_t z, int64_t y, int64_t x) const { return ((b * d + z) * h + y) * w + x; }
};

// Submanifold pairs by merging: with rows sorted by key, the rows at a fixed (dz, dy)
// offset from row r form a key range that only moves forward as r does, so one pointer
// per (kz, ky) walks the rows once. No hashing; memory is read in order.
// The rulebook is symmetric: offset k pairs (in j, out r) where the mirrored offset K-1-k
// pairs (in r, out j), and in the same order, since one offset moves every key by the same amount
// (rows ascending are neighbours ascending). So only the offsets before the centre are searched,
// the centre pairs each row with itself, and the offsets after it are the mirrored lists.
void subm_pairs_sorted(const int32_t* indices, const int64_t* keys, int64_t n, const Grid& g, const int32_t* ksize,
                       const int32_t* pad, const int32_t* dil, int32_t* pair_in, int32_t* pair_out, int32_t* counts) {
    const int kzy = ksize[0] * ksize[1];
    const int64_t kvol = static_cast<int64_t>(kzy) * ksize[2], centre = kvol / 2;
    const int centre_row = kzy / 2, centre_x = ksize[2] / 2;
    std::vector<int64_t> ptr(centre_row + 1, 0);
    for (int64_t r = 0; r < n; ++r) {
        const int32_t* v = indices + 4 * r;
        for (int c = 0; c <= centre_row; ++c) {  // the (z, y) rows up to the centre's
            const int64_t z = v[1] - pad[0] + (c / ksize[1]) * dil[0];
            const int64_t y = v[2] - pad[1] + (c % ksize[1]) * dil[1];
            if (z < 0 || z >= g.d || y < 0 || y >= g.h) continue;
            const int64_t x_lo = v[3] - pad[2], x_hi = v[3] - pad[2] + (ksize[2] - 1) * dil[2];
            const int64_t lo = g.key(v[0], z, y, x_lo < 0 ? 0 : x_lo);
            const int64_t hi = g.key(v[0], z, y, x_hi >= g.w ? g.w - 1 : x_hi);
            int64_t j = ptr[c];
            while (j < n && keys[j] < lo) ++j;
            ptr[c] = j;
            for (; j < n && keys[j] <= hi; ++j) {
                int64_t dx = indices[4 * j + 3] - x_lo;
                if (dil[2] != 1) {  // (the division only where the kernel is dilated)
                    if (dx % dil[2]) continue;
                    dx /= dil[2];
                }
                if (c == centre_row && dx >= centre_x) break;  // the centre and after: below
                const int64_t k = static_cast<int64_t>(c) * ksize[2] + dx;
                const int64_t cnt = counts[k]++;
                pair_in[k * n + cnt] = static_cast<int32_t>(j);
                pair_out[k * n + cnt] = static_cast<int32_t>(r);
            }
        }
    }
    for (int64_t r = 0; r < n; ++r) pair_in[centre * n + r] = pair_out[centre * n + r] = static_cast<int32_t>(r);
    counts[centre] = static_cast<int32_t>(n);
    for (int64_t k = 0; k < centre; ++k) {
        const int64_t m = kvol - 1 - k;
        counts[m] = counts[k];
        std::memcpy(pair_in + m * n, pair_out + k * n, sizeof(int32_t) * counts[k]);
        std::memcpy(pair_out + m * n, pair_in + k * n, sizeof(int32_t) * counts[k]);
    }
}

void subm_pairs_hashed(const int32_t* indices, int64_t n, const Grid& g, const int32_t* ksize, const int32_t* pad,
                       const int32_t* dil, int32_t* pair_in, int32_t* pair_out, int32_t* counts) {
    RowMap map(n);
    for (int64_t r = 0; r < n; ++r) {
        const int32_t* v = indices + 4 * r;
        map.find_or_insert(g.key(v[0], v[1], v[2], v[3]), static_cast<int32_t>(r));
    }
    for (int64_t r = 0; r < n; ++r) {
        const int32_t* v = indices + 4 * r;
        int64_t k = 0;
        for (int kz = 0; kz < ksize[0]; ++kz) {
            const int64_t z = v[1] - pad[0] + kz * dil[0];
            for (int ky = 0; ky < ksize[1]; ++ky) {
                const int64_t y = v[2] - pad[1] + ky * dil[1];
                for (int kx = 0; kx < ksize[2]; ++kx, ++k) {
                    const int64_t x = v[3] - pad[2] + kx * dil[2];
                    if (z < 0 || z >= g.d || y < 0 || y >= g.h || x < 0 || x >= g.w) continue;
                    const int32_t j = map.find(g.key(v[0], z, y, x));
                    if (j < 0) continue;
                    const int64_t c = counts[k]++;
                    pair_in[k * n + c] = j;
                    pair_out[k * n + c] = static_cast<int32_t>(r);
                }
            }
        }
    }
}

// Calls f(r, k, key) for every input row r and kernel offset k that reach an output
// of a strided convolution (key: the output's linear index), rows in order, then offsets.
// The offsets along one axis by which input coordinate v reaches an output: ks[i] the
// offset, os[i] the output coordinate (at most ksize of them); returns how many.
inline int axis_outputs(int64_t v, int ksize, int stride, int pad, int dil, int64_t size, int* ks, int64_t* os) {
    int m = 0;
    for (int k = 0; k < ksize; ++k) {
        const int64_t t = v + pad - static_cast<int64_t>(k) * dil;
        if (t < 0 || t % stride) continue;
        const int64_t o = t / stride;
        if (o >= size) continue;
        ks[m] = k;
        os[m] = o;
        ++m;
    }
    return m;
}

// axis_outputs of every coordinate lo <= v < hi of one axis, solved once per call.
struct AxisTable {
    int64_t lo = 0;
    int width = 0;                // at most this many (offset, output) per coordinate: the kernel size
    std::vector<int> count, ks;   // count[v - lo]; ks[(v - lo) * width + i]
    std::vector<int64_t> os;      // os[(v - lo) * width + i]
    AxisTable(int64_t lo_, int64_t hi, int ksize, int stride, int pad, int dil, int64_t out_size)
        : lo(lo_), width(ksize), count(hi - lo_), ks((hi - lo_) * ksize), os((hi - lo_) * ksize) {
        for (int64_t v = lo; v < hi; ++v)
            count[v - lo] = axis_outputs(v, ksize, stride, pad, dil, out_size, &ks[(v - lo) * ksize],
                                         &os[(v - lo) * ksize]);
    }
    int64_t at(int64_t v) const { return v - lo; }
};

// Calls f(r, k, key) for every input row r and kernel offset k that reach an output
// of a strided convolution (key: the output's linear index), rows in order, then offsets.
// The three axes are solved apart, each coordinate once (AxisTable): a stride-2 kernel of 3
// leaves at most 2 x 2 x 2 of the 27 offsets, and no division runs per row.
template <typename F>
void for_each_strided_output(const int32_t* indices, int64_t n, const Grid& g, const int32_t* ksize,
                             const int32_t* stride, const int32_t* pad, const int32_t* dil, F f) {
    int64_t lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};  // the input coordinates' range per axis (z, y, x)
    for (int64_t r = 0; r < n; ++r)
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min<int64_t>(lo[a], indices[4 * r + 1 + a]);
            hi[a] = std::max<int64_t>(hi[a], indices[4 * r + 1 + a] + 1);
        }
    const AxisTable tz(lo[0], hi[0], ksize[0], stride[0], pad[0], dil[0], g.d);
    const AxisTable ty(lo[1], hi[1], ksize[1], stride[1], pad[1], dil[1], g.h);
    const AxisTable tx(lo[2], hi[2], ksize[2], stride[2], pad[2], dil[2], g.w);
    for (int64_t r = 0; r < n; ++r) {
        const int32_t* v = indices + 4 * r;
        const int64_t iz = tz.at(v[1]), iy = ty.at(v[2]), ix = tx.at(v[3]);
        const int nz = tz.count[iz], ny = ty.count[iy], nx = tx.count[ix];
        const int* kz = &tz.ks[iz * tz.width];
        const int* ky = &ty.ks[iy * ty.width];
        const int* kx = &tx.ks[ix * tx.width];
        const int64_t* oz = &tz.os[iz * tz.width];
        const int64_t* oy = &ty.os[iy * ty.width];
        const int64_t* ox = &tx.os[ix * tx.width];
        for (int a = 0; a < nz; ++a)
            for (int b = 0; b < ny; ++b)
                for (int c = 0; c < nx; ++c)
                    f(r, (static_cast<int64_t>(kz[a]) * ksize[1] + ky[b]) * ksize[2] + kx[c],
                      g.key(v[0], oz[a], oy[b], ox[c]));
    }
}

void write_output_index(const Grid& g, int64_t key, int32_t* w) {
    w[3] = static_cast<int32_t>(key % g.w);
    key /= g.w;
    w[2] = static_cast<int32_t>(key % g.h);
    key /= g.h;
    w[1] = static_cast<int32_t>(key % g.d);
    w[0] = static_cast<int32_t>(key / g.d);
}

// Output grids up to this many cells (x batch) number their outputs through a dense bitmap
// (a CPU recipe's first down-sampling: 2 x 11 x 160 x 160, 70 KB); larger ones through a hash map.
constexpr int64_t kDenseCells = int64_t(1) << 23;

// Dense bitmap: mark the outputs, number them in raster order (an output's row is the number of
// marked cells before it: a word's running total plus a popcount within the word), then pair.
// One bit a cell instead of a 4-byte table keeps the marking and the lookups in cache.
int64_t strided_pairs_dense(const int32_t* indices, int64_t n, const Grid& g, int64_t n_batch, const int32_t* ksize,
                            const int32_t* stride, const int32_t* pad, const int32_t* dil, int64_t out_capacity,
                            int32_t* out_indices, int32_t* pair_in, int32_t* pair_out, int32_t* counts) {
    const int64_t words = (n_batch * g.d * g.h * g.w + 63) / 64;
    std::vector<uint64_t> marked(words, 0);
    for_each_strided_output(indices, n, g, ksize, stride, pad, dil,
                            [&](int64_t, int64_t, int64_t key) { marked[key >> 6] |= uint64_t(1) << (key & 63); });
    std::vector<int32_t> before(words);  // outputs in the words before
    int64_t n_out = 0;
    for (int64_t w = 0; w < words; ++w) {
        before[w] = static_cast<int32_t>(n_out);
        for (uint64_t bits = marked[w]; bits; bits &= bits - 1) {
            if (n_out >= out_capacity) return -1;
            write_output_index(g, w * 64 + __builtin_ctzll(bits), out_indices + 4 * n_out);
            ++n_out;
        }
    }
    for_each_strided_output(indices, n, g, ksize, stride, pad, dil, [&](int64_t r, int64_t k, int64_t key) {
        const uint64_t below = marked[key >> 6] & ((uint64_t(1) << (key & 63)) - 1);
        const int64_t c = counts[k]++;
        pair_in[k * n + c] = static_cast<int32_t>(r);
        pair_out[k * n + c] = before[key >> 6] + __builtin_popcountll(below);
    });
    return n_out;
}

// Hash map: number the outputs by first appearance while pairing, then renumber in raster order.
int64_t strided_pairs_hashed(const int32_t* indices, int64_t n, const Grid& g, const int32_t* ksize,
                             const int32_t* stride, const int32_t* pad, const int32_t* dil, int64_t out_capacity,
                             int32_t* out_indices, int32_t* pair_in, int32_t* pair_out, int32_t* counts) {
    RowMap map(n);  // grows as outputs appear
    std::vector<int64_t> out_keys;
    out_keys.reserve(n * 2);
    bool full = false;
    for_each_strided_output(indices, n, g, ksize, stride, pad, dil, [&](int64_t r, int64_t k, int64_t key) {
        if (full) return;
        const int64_t n_out = static_cast<int64_t>(out_keys.size());
        if (n_out >= out_capacity && map.find(key) < 0) {
            full = true;
            return;
        }
        const int32_t o = map.find_or_insert(key, static_cast<int32_t>(n_out));
        if (o == n_out) out_keys.push_back(key);
        const int64_t c = counts[k]++;
        pair_in[k * n + c] = static_cast<int32_t>(r);
        pair_out[k * n + c] = o;
    });
    if (full) return -1;
    const int64_t n_out = static_cast<int64_t>(out_keys.size());
    std::vector<int32_t> order(n_out);
    for (int64_t o = 0; o < n_out; ++o) order[o] = static_cast<int32_t>(o);
    std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) { return out_keys[a] < out_keys[b]; });
    std::vector<int32_t> rank(n_out);
    for (int64_t q = 0; q < n_out; ++q) {
        rank[order[q]] = static_cast<int32_t>(q);
        write_output_index(g, out_keys[order[q]], out_indices + 4 * q);
    }
    const int64_t kvol = static_cast<int64_t>(ksize[0]) * ksize[1] * ksize[2];
    for (int64_t k = 0; k < kvol; ++k)
        for (int64_t c = 0; c < counts[k]; ++c) pair_out[k * n + c] = rank[pair_out[k * n + c]];
    return n_out;
}

}  // namespace

extern "C" {

// Returns the number of output rows, or -1 when more than out_capacity outputs arise.
// indices: (n, 4) int32 (b, z, y, x), unique; shapes (z, y, x); out_indices:
// (out_capacity, 4) (unused for a submanifold convolution); pairs: (2, K, n) filled
// with -1 by the caller; counts: (K,) zeroed by the caller.
int64_t cp3d_rulebook(const int32_t* indices, int64_t n, const int32_t* in_shape, const int32_t* out_shape,
                      const int32_t* ksize, const int32_t* stride, const int32_t* pad, const int32_t* dil, int subm,
                      int64_t out_capacity, int32_t* out_indices, int32_t* pairs, int32_t* counts) {
    const int64_t kvol = static_cast<int64_t>(ksize[0]) * ksize[1] * ksize[2];
    int32_t* pair_in = pairs;
    int32_t* pair_out = pairs + kvol * n;
    const Grid g{out_shape[0], out_shape[1], out_shape[2]};
    if (subm) {
        std::vector<int64_t> keys(n);
        bool sorted = true;
        for (int64_t r = 0; r < n; ++r) {
            const int32_t* v = indices + 4 * r;
            keys[r] = g.key(v[0], v[1], v[2], v[3]);
            if (r > 0 && keys[r] <= keys[r - 1]) sorted = false;
        }
        if (sorted)
            subm_pairs_sorted(indices, keys.data(), n, g, ksize, pad, dil, pair_in, pair_out, counts);
        else
            subm_pairs_hashed(indices, n, g, ksize, pad, dil, pair_in, pair_out, counts);
        return n;
    }
    int64_t n_batch = 0;
    for (int64_t r = 0; r < n; ++r) n_batch = std::max<int64_t>(n_batch, indices[4 * r] + 1);
    if (n_batch * g.d * g.h * g.w <= kDenseCells)
        return strided_pairs_dense(indices, n, g, n_batch, ksize, stride, pad, dil, out_capacity, out_indices,
                                   pair_in, pair_out, counts);
    return strided_pairs_hashed(indices, n, g, ksize, stride, pad, dil, out_capacity, out_indices, pair_in, pair_out,
                                counts);
}

}  // extern "C"
