// tools/bench_retrieval.h: the retrieval workloads of `kinematch bench`
// (paper §7, Tables 1-3, and quality), and what every workload shares.
//
// Thread safety: one BenchContext per bench run; workloads run in turn.

#ifndef KINEMATCH_TOOLS_BENCH_RETRIEVAL_H_
#define KINEMATCH_TOOLS_BENCH_RETRIEVAL_H_

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "core/database.h"

namespace kinematch::tools {

// Shared by every workload: parsed once, printed in the setup header.
struct BenchContext {
  std::string index_path;
  std::unique_ptr<Database> db;   // only for workloads that take --index
  std::vector<std::string> args;  // the workload's own flags
  std::string json_path;          // --json OUT.jsonl, appended
  std::FILE* json = nullptr;
};

// Host, CPU model, cores, memory, date.
void PrintMachine();

// Median of v (mean of the middle two for an even count); 0 if empty.
double Median(std::vector<double> v);

int BenchMatch(BenchContext* ctx);
int BenchBuild(BenchContext* ctx);
int BenchQuery(BenchContext* ctx);
int BenchFeatures(BenchContext* ctx);
int BenchQuality(BenchContext* ctx);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_BENCH_RETRIEVAL_H_
