#pragma once

// One step of the search's dynamic programming, forward and backward, over the dense transition
// matrices (search.cc) or without them (pruned_search.cc): the pieces synth/passes.cc keeps
// passes with. Internal to synth/.

#include <cstdint>
#include <vector>

#include "synth/costs.h"
#include "synth/library.h"
#include "synth/search.h"

namespace efase::synth::steps {

// Forward: in[b] = min_a prev[a] + m[a][b] over the `prev.size()` rows of m (`cols` columns),
// arg[b] the a of the minimum (the first of equal ones; not written when arg is null). Rows of
// infinite cost are skipped.
void DenseIncoming(
    const std::vector<float>& prev, const float* m, int cols, std::vector<float>& in, int32_t* arg);
// Backward: out[a] = min_b m[a][b] + w[b] over the `rows` rows of m.
void DenseOutgoing(const float* m, int rows, const std::vector<float>& w, std::vector<float>& out);

// The same without the matrices: from the candidates `from` (costs `prev`) to `to`, the
// transition costs computed only where bounds do not rule them out (pruned_search.cc), on up to
// `threads` threads; `stats` (when not null) counts what was touched.
void PrunedIncoming(const NodeLibrary& library,
                    const std::vector<int>& from,
                    const std::vector<float>& prev,
                    const std::vector<int>& to,
                    const CostOptions& options,
                    std::vector<float>& in,
                    int32_t* arg,
                    int threads,
                    PrunedStats* stats);
void PrunedOutgoing(const NodeLibrary& library,
                    const std::vector<int>& from,
                    const std::vector<int>& to,
                    const std::vector<float>& w,
                    const CostOptions& options,
                    std::vector<float>& out,
                    int threads,
                    PrunedStats* stats);

// The b of min_b TC(a, b) + w[b] for one library slot `a` (the first of equal ones; −1 when
// every w is infinite): the next node of a path read forward from a backward pass.
int BestNext(const NodeLibrary& library,
             int a,
             const std::vector<int>& to,
             const std::vector<float>& w,
             const CostOptions& options);

// The pruned steps' kernels without AVX2 even where the machine has it (for tests: both must
// give the same answers).
void UseGenericKernels(bool generic);

}  // namespace efase::synth::steps
