#pragma once
// The storage of a run's log channels. A run writes about 20 MB of fresh log (the paper's job:
// 10 channels of 6 doubles, the time and the saturation bits every T_An), and every fresh 4 KiB
// page costs a page fault and its zeroing, about 3 us in this VM (20-26 ms for such a log, some
// 0.5 us per control step). Channels of a megabyte or more are therefore kept in blocks aligned
// to 2 MiB and advised as transparent huge pages (Linux's default THP mode "madvise" gives them
// only to memory that asks), 512 times fewer faults, and a freed block is kept for the next run's
// log (LogBlocks): a process that runs many jobs (a sweep's worker, a loop in Python) then writes
// into pages it already has, which the kernel need neither fault in nor zero.

#include <array>
#include <cstddef>
#include <cstdlib>
#include <mutex>
#include <new>
#include <utility>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#if defined(__SANITIZE_ADDRESS__)
#define SERVOARM_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SERVOARM_ASAN 1
#endif
#endif
#if defined(SERVOARM_ASAN)
#include <sanitizer/asan_interface.h>  // kept blocks poisoned: a view that outlives its log is caught
#endif

namespace servoarm {

/// The large blocks that runs' logs have freed, for the next runs to take (by exact size), at
/// most kSlots blocks and kKeptBytes in all. A block of a size that no longer comes makes room
/// for one that does; what finds no room is freed.
class LogBlocks {
public:
    static constexpr std::size_t kKeptBytes = std::size_t(64) << 20;  // 64 MiB: three paper jobs' logs
    static constexpr std::size_t kSlots = 32;

    /// A kept block of `bytes`, or nullptr.
    static void* take(std::size_t bytes) noexcept {
        std::lock_guard<std::mutex> lock(mutex_);
        for (Block& b : kept_)
            if (b.pointer != nullptr && b.bytes == bytes) {
                void* p = b.pointer;
#if defined(SERVOARM_ASAN)
                ASAN_UNPOISON_MEMORY_REGION(p, bytes);
#endif
                b = Block{nullptr, 0};
                kept_bytes_ -= bytes;
                return p;
            }
        return nullptr;
    }

    /// Keep the block (made with std::aligned_alloc) if there is room, after freeing kept blocks
    /// of other sizes if need be; false: the caller frees it.
    static bool keep(void* p, std::size_t bytes) noexcept {
        std::lock_guard<std::mutex> lock(mutex_);
        for (Block& b : kept_)
            if (!has_room(bytes) && b.pointer != nullptr && b.bytes != bytes) release(b);
        if (!has_room(bytes)) return false;
        for (Block& b : kept_)
            if (b.pointer == nullptr) {
#if defined(SERVOARM_ASAN)
                ASAN_POISON_MEMORY_REGION(p, bytes);
#endif
                b = Block{p, bytes};
                kept_bytes_ += bytes;
                return true;
            }
        return false;
    }

private:
    struct Block {
        void* pointer;
        std::size_t bytes;
    };

    static bool has_room(std::size_t bytes) noexcept {
        if (kept_bytes_ + bytes > kKeptBytes) return false;
        for (const Block& b : kept_)
            if (b.pointer == nullptr) return true;
        return false;
    }

    static void release(Block& b) noexcept {
#if defined(SERVOARM_ASAN)
        ASAN_UNPOISON_MEMORY_REGION(b.pointer, b.bytes);
#endif
        std::free(b.pointer);
        kept_bytes_ -= b.bytes;
        b = Block{nullptr, 0};
    }

    static inline std::mutex mutex_;
    static inline std::array<Block, kSlots> kept_{};  // value-initialised: all empty
    static inline std::size_t kept_bytes_ = 0;
};

/// A std::allocator for log channels: large blocks on huge pages where the system gives them,
/// and elements left uninitialised by resize() (the run writes every row it keeps, and the log
/// is cut to those rows), so that no page is touched twice.
template <class T>
struct LogAllocator {
    using value_type = T;
    static constexpr std::size_t kHugePage = std::size_t(1) << 21;  // 2 MiB, x86-64's and arm64's
    static constexpr std::size_t kHugeFrom = std::size_t(1) << 20;  // smaller blocks: plain new

    LogAllocator() = default;
    template <class U>
    LogAllocator(const LogAllocator<U>&) noexcept {}

    T* allocate(std::size_t n) {
        if (n > std::size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
        const std::size_t bytes = n * sizeof(T);
        if (bytes < kHugeFrom) return static_cast<T*>(::operator new(bytes));
        const std::size_t rounded = round_up(bytes);
        if (void* kept = LogBlocks::take(rounded)) return static_cast<T*>(kept);
        void* p = std::aligned_alloc(kHugePage, rounded);
        if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
        madvise(p, rounded, MADV_HUGEPAGE);  // a hint: without THP the pages are ordinary ones
#endif
        return static_cast<T*>(p);
    }

    void deallocate(T* p, std::size_t n) noexcept {
        if (n * sizeof(T) < kHugeFrom)
            ::operator delete(p);
        else if (!LogBlocks::keep(p, round_up(n * sizeof(T))))
            std::free(p);
    }

    static std::size_t round_up(std::size_t bytes) noexcept { return (bytes + kHugePage - 1) / kHugePage * kHugePage; }

    /// resize() default-initialises (leaves doubles unwritten) instead of zeroing.
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }

    template <class U>
    bool operator==(const LogAllocator<U>&) const noexcept {
        return true;
    }
    template <class U>
    bool operator!=(const LogAllocator<U>&) const noexcept {
        return false;
    }
};

/// One channel of a run's log: rows of values, row-major.
template <class T>
using LogChannel = std::vector<T, LogAllocator<T>>;

}  // namespace servoarm
