#pragma once

// The acoustic model the automatic aligner scores speech with: Debian's `pocketsphinx-en-us`
// (CMU Sphinx US English, 16 kHz), read from its parameter files, without pocketsphinx's decoder.
//
// The model is phonetically tied (PTM): 42 base phones (39 ARPAbet phones, SIL and two noise
// phones), each phone in context a 3-state left-to-right HMM whose states are senones (5,126 in
// all); every senone is a mixture of its base phone's codebook of Gaussians (128 a stream) over
// three streams of the 39-dimensional feature (cepstra, deltas, double deltas; align/features.h).
// Files read (their layouts are written at the top of each file or in the Sphinx parameter-file
// format "s3": text header up to "endhdr\n", a byte-order word 0x11223344, counts, float32 data):
//   mdef                 binary model definition ("BMDF"): phones, context tree, senone sequences
//   means, variances     s3: codebooks × streams × densities × dims
//   sendump              mixture weights, uint8 negated logarithms (base 1.0001, >> 10)
//   transition_matrices  s3: per matrix 3 × 4 transition counts (state → itself, next, one after)
//   feat.params          the front end's settings (lowerf, upperf, nfilt, lifter, ...)
//
// An AcousticModel is immutable once loaded: share one between threads.

#include <array>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace efase::align {

// Where Debian's pocketsphinx-en-us installs its model.
inline constexpr const char* kDefaultAcousticModelDir = "/usr/share/pocketsphinx/model/en-us/en-us";

// The position of a phone in its word, as the model's context tree names it.
enum class WordPosition { kInternal = 0, kBegin = 1, kEnd = 2, kSingle = 3 };

// A phone's HMM: its three emitting states' senones and its transition matrix.
struct PhoneHmm {
  std::array<int, 3> senones{};
  int tmat = 0;
  bool context_dependent = false;  // a triphone of the model (false: its base phone's HMM)
};

class AcousticModel {
 public:
  static constexpr int kStates = 3;   // emitting states a phone
  static constexpr int kStreams = 3;  // feature streams
  static constexpr int kStreamDims = 13;
  static constexpr int kFeatureDims = kStreams * kStreamDims;

  // Reads the model in `dir`. Errors name the file and what is wrong (missing, a wrong magic
  // word, counts that disagree between files, a truncated array).
  static Result<std::shared_ptr<const AcousticModel>> Load(const std::string& dir);

  // The model in kDefaultAcousticModelDir, loaded once per process (thread-safe).
  static Result<std::shared_ptr<const AcousticModel>> Default();

  const std::string& dir() const { return dir_; }
  int phone_count() const { return static_cast<int>(phones_.size()); }
  int senone_count() const { return static_cast<int>(senone_codebook_.size()); }
  const std::string& phone_name(int phone) const { return phones_[phone]; }
  // The base phone called `name` ("AH", "SIL"), or -1.
  int PhoneId(std::string_view name) const;
  int silence() const { return silence_; }
  // True for the noise phones (+NSN+, +SPN+), which stand for silence as a context.
  bool IsFiller(int phone) const { return filler_[phone]; }

  // The HMM of `phone` between `left` and `right` (base phones; fillers count as silence) at
  // `position` in its word: the model's triphone when it has one, else the same triphone at any
  // other word position, else the base phone's own HMM.
  PhoneHmm Hmm(int phone, int left, int right, WordPosition position) const;
  PhoneHmm BaseHmm(int phone) const;

  // Natural-log transition probability of matrix `tmat` from state `from` (0..2) to `to`
  // (from..from+2, 3 being the exit); -infinity where the model allows no transition.
  float LogTransition(int tmat, int from, int to) const { return log_tmat_[tmat][from][to]; }

  // The base phone whose codebook senone `senone` mixes.
  int SenoneCodebook(int senone) const { return senone_codebook_[senone]; }

  // Front-end settings read from feat.params ("-name value" pairs), e.g. "lowerf" → "130".
  const std::map<std::string, std::string>& feature_params() const { return feature_params_; }

  // Gaussian parameters, for scoring (align/acoustic_scores.h): for codebook c, stream f,
  // density k, dimension d at [((c * kStreams + f) * kDensities + k) * kStreamDims + d].
  int densities() const { return densities_; }
  const std::vector<float>& means() const { return means_; }
  const std::vector<float>& variances() const { return variances_; }  // floored at 1e-4
  // Mixture weights (linear, each senone's stream sums to 1): senone s, stream f, density k
  // at [(s * kStreams + f) * densities + k].
  const std::vector<float>& mixture_weights() const { return weights_; }

 private:
  struct TreeNode {
    int ctx = 0;
    int children = 0;
    int target = 0;  // first child's index, or the phone id at a leaf
  };
  struct PhoneEntry {
    int sseq = 0;
    int tmat = 0;
  };

  Status ReadMdef(const std::string& path);
  // ReadMdef's last step: which base phone's codebook each senone mixes (that of the base phone
  // whose HMMs use it, found through the context tree).
  Status AssignSenoneCodebooks(const std::string& path, int n_ci, int n_sen);
  Status ReadGaussians(const std::string& dir);
  Status ReadWeights(const std::string& path);
  Status ReadTransitions(const std::string& path);
  Status ReadFeatureParams(const std::string& path);
  int FindPhone(int phone, int left, int right, int position) const;
  PhoneHmm HmmOf(int phone_entry) const;

  std::string dir_;
  std::vector<std::string> phones_;
  std::vector<bool> filler_;
  int silence_ = -1;
  std::vector<TreeNode> tree_;
  std::vector<PhoneEntry> entries_;       // base phones first, then triphones
  std::vector<std::array<int, 3>> sseq_;  // senone sequences
  std::vector<int> senone_codebook_;
  std::vector<std::array<std::array<float, 4>, 3>> log_tmat_;
  std::map<std::string, std::string> feature_params_;
  int densities_ = 0;
  std::vector<float> means_, variances_, weights_;
};

}  // namespace efase::align
