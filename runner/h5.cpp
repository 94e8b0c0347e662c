#include "h5.hpp"

#include "files.hpp"
#include "lsm/digest.hpp"

namespace lsm::io {

namespace {

// HDF5 builds every file in memory (the core driver, no backing store) and hands over its
// bytes; write_file_atomic alone touches the disk. A full disk or a failing device is then an
// ordinary write error with a clean exit, not an HDF5 handle that cannot close (libhdf5 1.10
// crashed at exit after a failed H5Fflush on a full disk: docs/RELIABILITY.md).
H5::FileAccPropList in_memory_access() {
    H5::FileAccPropList fapl;
    fapl.setCore(1u << 20, /*backing_store=*/false);
    return fapl;
}

// Core-driver files are named, and opening a memory image under the name of a file on disk
// fails ("file already exists"): each image gets a name of its own.
std::string image_name() {
    static int serial = 0;
    return "lsm-memory-image-" + std::to_string(++serial);
}

std::string h5_image(const std::function<void(H5::H5File&)>& fill) {
    H5::H5File file(image_name(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT,
                    in_memory_access());
    fill(file);
    file.flush(H5F_SCOPE_GLOBAL);
    const ssize_t n = H5Fget_file_image(file.getId(), nullptr, 0);
    if (n < 0) throw std::runtime_error("H5Fget_file_image failed");
    std::string image(static_cast<std::size_t>(n), '\0');
    if (H5Fget_file_image(file.getId(), image.data(), image.size()) != n)
        throw std::runtime_error("H5Fget_file_image failed");
    file.close();
    return image;
}

}  // namespace

// Opens the HDF5 file whose bytes are `image` (already read and, for checkpoints, checked):
// the library never opens the path itself, so it cannot block on it or see other bytes.
H5::H5File open_image(const std::string& image) {
    H5::FileAccPropList fapl = in_memory_access();
    if (H5Pset_file_image(fapl.getId(), const_cast<char*>(image.data()), image.size()) < 0)
        throw H5DataError("H5Pset_file_image failed");
    return H5::H5File(image_name(), H5F_ACC_RDONLY, H5::FileCreatPropList::DEFAULT, fapl);
}

void write_h5_atomic(const std::string& path, const std::function<void(H5::H5File&)>& fill,
                     bool checksum) {
    H5::Exception::dontPrint();
    std::string image;
    try {
        image = h5_image(fill);
    } catch (const H5::Exception& e) {
        throw OutputError("cannot write " + path + ": HDF5: " + e.getDetailMsg());
    } catch (const std::runtime_error& e) {
        throw OutputError("cannot write " + path + ": " + e.what());
    }
    write_file_atomic(path, image);
    if (checksum) write_file_atomic(checksum_path(path), sha256_hex(image) + "\n");
}

}  // namespace lsm::io
