// libFuzzer target for the checkpoint reader: any file must either load (digests verified) or
// be refused with a CheckpointError naming the reason. Another exception (e.g. an allocation
// from a size field nobody checked), a crash or a sanitizer report is a bug. Resume reads
// files that a crash, a full disk or a bad copy may have damaged, so this is the reader's
// hostile input.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // HDF5 reads files, not memory: one scratch file per fuzzing process.
    static const std::string path =
        "/tmp/lsm_fuzz_checkpoint_" + std::to_string(::getpid()) + ".h5";
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    try {
        (void)lsm::io::read_checkpoint(path);
    } catch (const lsm::io::CheckpointError&) {
        // the promised outcome for a damaged file
    }
    return 0;
}
