// Pre-integration table builds (paper 001: 20 s exact, 0.3 s fast for
// 256x256 on a 650 MHz Athlon). Run:
//   build/bin/nimbus_bench --benchmark_filter=Preintegration --benchmark_repetitions=5
#include <benchmark/benchmark.h>

#include "nimbus/media/preintegration.h"

namespace nimbus {
namespace {

TransferFunction benchTf() { return transferFunctionPreset("ct-bone").value(); }

// args: resolution, exact (1) or fast (0)
void BM_Preintegration2D(benchmark::State& state) {
  const TransferFunction tf = benchTf();
  PreintegrationParams p;
  p.resolution = int(state.range(0));
  p.method = state.range(1) ? PreintegrationMethod::Exact : PreintegrationMethod::Fast;
  for (auto _ : state) {
    auto t = PreintegrationTable2D::build(tf, p, 1.0);
    benchmark::DoNotOptimize(t.entry(1, 2));
  }
}
BENCHMARK(BM_Preintegration2D)->ArgNames({"n", "exact"})->Args({256, 0})->Args({256, 1})->Unit(benchmark::kMillisecond);

// The clouds' 3D table (004): 64 x 64 values, 128 lengths.
void BM_Preintegration3D(benchmark::State& state) {
  const TransferFunction tf = transferFunctionPreset("cloud").value();
  PreintegrationParams p;
  p.resolution = 64;
  p.method = state.range(0) ? PreintegrationMethod::Exact : PreintegrationMethod::Fast;
  for (auto _ : state) {
    auto t = PreintegrationTable3D::build(tf, p, 128, 8.0);
    benchmark::DoNotOptimize(t.slice(3).entry(1, 2));
  }
}
BENCHMARK(BM_Preintegration3D)->ArgNames({"exact"})->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// A local edit (one opacity point of ct-bone moved) on the exact 256x256 table.
void BM_PreintegrationLocalUpdate(benchmark::State& state) {
  const TransferFunction a = benchTf();
  std::vector<OpacityPoint> o = a.opacityPoints();
  o[3].alpha = 0.2;
  const TransferFunction b = TransferFunction::create(a.colorPoints(), o).value();
  double lo, hi;
  changedRange(a, b, lo, hi);
  PreintegrationParams p;
  auto t = PreintegrationTable2D::build(a, p, 1.0);
  bool flip = false;
  for (auto _ : state) {
    t.update(flip ? a : b, lo, hi);
    flip = !flip;
  }
  state.counters["entries_updated"] = double(t.lastUpdatedEntries());
}
BENCHMARK(BM_PreintegrationLocalUpdate)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nimbus
BENCHMARK_MAIN();
