// SPDX-License-Identifier: Apache-2.0
// The `labelpose` program's global operator new and cv::Mat's default allocator: malloc and
// cv::fastMalloc, as libstdc++'s and OpenCV's own, and large blocks asked to be backed by
// transparent huge pages.
//
// Why: `labelpose detect` runs the pipeline once, so every page it uses is touched for the first
// time, and a first touch is a page fault (about 6 us each on the 2-core machines of
// docs/performance.md, 12 000 of them in one run). Most are OpenCV's MSER: for each image it
// holds per-pixel state in std::vectors (about 18 MB at a 640x480 detection image), allocated
// and value-initialised inside OpenCV, where no option of ours reaches. Debian's kernels offer
// huge pages to the mappings that ask for them (transparent_hugepage=madvise): a 2 MB page is
// one fault where 4 KB pages are 512. glibc's own switch for this (the glibc.malloc.hugetlb
// tunable) is read from the environment before main() and so cannot be set by the program.
//
// Blocks of 4 MB or more: their 2 MB-aligned inside only, as the rest may share its pages with
// other blocks. glibc serves blocks this large from their own mapping, untouched until used; where
// it serves one from memory already in use, the advice changes nothing but may later let the kernel
// merge pages. Blocks of 256 kB up to 4 MB (MSER's per-pixel index vectors at 1.2 MB, for one) have
// no such inside or a small one: they get whole huge pages of their own, 2 MB-aligned and rounded
// up to 2 MB. A 256 kB block then holds 2 MB of memory, 8 times its size; a program of this
// command line's kind holds few such blocks at once (`labelpose detect`: peak RSS 80 -> 98 MB,
// `labelpose calibrate` on OpenCV's 14 pairs of 640x480 73 -> 77 MB), and one 2 MB fault costs
// less than the 64 faults of 4 kB that even the smallest of them takes (a touch test here: 112 us
// a huge page, 8.5 us a small one). Where the kernel offers no huge pages, madvise fails and is
// ignored: the memory is the same, only the faults differ.
//
// Blocks under 256 kB come from the C allocator, which glibc serves in 4 kB pages. The program
// links jemalloc instead, and malloc_conf below sets its `thp:always` mode: the extents it
// carves small blocks from are then advised to huge pages too. On the sample pair that took the
// faults of a whole `labelpose detect` from 4 005 to 1 574 and the pipeline's run from 64 to
// 53 ms (docs/performance.md, stop 20).
//
// Not in sanitizer builds (tools/CMakeLists.txt): their runtimes bring their own operator new
// and malloc.
// The file name ends in _main so that labelpose_module() leaves it out of the tools library:
// it belongs to the program, not to whatever links the library.

#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <new>
#include <opencv2/core.hpp>

// jemalloc's options, read at its first allocation: arenas and its own metadata in huge pages.
extern "C" {
const char* malloc_conf = "thp:always,metadata_thp:always";
}

namespace {

constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kWholePagesFrom = kHugePage / 8;  // 256 kB

// n >= kWholePagesFrom; the block is freed with std::free.
void* allocate_pages(std::size_t n) {
  if (n < 2 * kHugePage) {
    const std::size_t whole = (n + kHugePage - 1) & ~(kHugePage - 1);
    void* a = std::aligned_alloc(kHugePage, whole);
    if (a == nullptr) throw std::bad_alloc();
    madvise(a, whole, MADV_HUGEPAGE);
    return a;
  }
  void* p = nullptr;  // 64-byte aligned as cv::fastMalloc's blocks
  if (posix_memalign(&p, 64, n) != 0) throw std::bad_alloc();
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = (begin + kHugePage - 1) & ~(kHugePage - 1);
  const std::uintptr_t last = (begin + n) & ~(kHugePage - 1);
  if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
  return p;
}

void* allocate(std::size_t n) {
  if (n >= kWholePagesFrom) return allocate_pages(n);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

// cv::Mat's pixels (images, pyramids, filter buffers, inside OpenCV too) are allocated by
// OpenCV's default MatAllocator with cv::fastMalloc, past operator new. This one places them as
// allocate() does; below 256 kB it is cv::fastMalloc, as OpenCV's own (64-byte aligned).
class HugePageMatAllocator final : public cv::MatAllocator {
 public:
  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data0, std::size_t* step,
                         cv::AccessFlag, cv::UMatUsageFlags) const override {
    // Rows are packed (step = the row below's size) unless the caller's data gives its own.
    std::size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step != nullptr) {
        if (data0 != nullptr && step[i] != cv::Mat::AUTO_STEP)
          total = step[i];
        else
          step[i] = total;
      }
      total *= static_cast<std::size_t>(sizes[i]);
    }
    auto* u = new cv::UMatData(this);
    if (data0 != nullptr) {
      u->data = u->origdata = static_cast<uchar*>(data0);
      u->flags |= cv::UMatData::USER_ALLOCATED;
    } else {
      u->data = u->origdata = static_cast<uchar*>(total >= kWholePagesFrom ? allocate_pages(total)
                                                                           : cv::fastMalloc(total));
    }
    u->size = total;
    return u;
  }
  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override {
    return u != nullptr;
  }
  void deallocate(cv::UMatData* u) const override {
    if (u == nullptr) return;
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) {
      if (u->size >= kWholePagesFrom)
        std::free(u->origdata);
      else
        cv::fastFree(u->origdata);
    }
    delete u;
  }
};

// Set before main() (OpenCV keeps the default in a function-local static, so the order of
// static initialisers does not matter) and never destroyed: Mats that outlive main() still
// name it.
const bool kMatAllocatorSet = [] {
  cv::Mat::setDefaultAllocator(new HugePageMatAllocator);
  return true;
}();

}  // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
