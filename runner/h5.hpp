// HDF5 helpers shared by every HDF5 output (checkpoints, snapshots, the time series): typed
// attributes and 1-D datasets, and files built in memory and written by the one atomic writer.
#pragma once

#include <H5Cpp.h>

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace lsm::io {

// An attribute or dataset a reader needs is missing or has the wrong shape or type.
struct H5DataError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Files read back whole (checkpoints, snapshots) are refused above this size; none comes near
// it (a 16.8 M-particle State is about 3 GB).
inline constexpr std::uintmax_t kMaxH5Bytes = std::uintmax_t{64} << 30;

template <class T>
const H5::PredType& h5type() {
    if constexpr (std::is_same_v<T, double>)
        return H5::PredType::NATIVE_DOUBLE;
    else if constexpr (std::is_same_v<T, std::int64_t>)
        return H5::PredType::NATIVE_INT64;
    else if constexpr (std::is_same_v<T, std::uint64_t>)
        return H5::PredType::NATIVE_UINT64;
    else if constexpr (std::is_same_v<T, std::int32_t>)
        return H5::PredType::NATIVE_INT32;
    else
        return H5::PredType::NATIVE_UINT8;
}

inline void string_attr(H5::H5Object& obj, const char* name, const std::string& v) {
    H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
    st.setCset(H5T_CSET_UTF8);
    H5::Attribute a = obj.createAttribute(name, st, H5::DataSpace(H5S_SCALAR));
    const char* p = v.c_str();
    a.write(st, &p);
}

// A short string as a fixed-length attribute (NUL-terminated): its bytes sit in the object's
// header, so reading it never follows a pointer into a heap of the file (a variable-length
// string's global-heap entry carries its own size, which HDF5 trusts: a damaged one made it
// read past the heap and crash). Checkpoints use these, and byte datasets for long text.
inline void fixed_string_attr(H5::H5Object& obj, const char* name, const std::string& v) {
    H5::StrType st(H5::PredType::C_S1, v.size() + 1);
    st.setStrpad(H5T_STR_NULLTERM);
    st.setCset(H5T_CSET_UTF8);
    H5::Attribute a = obj.createAttribute(name, st, H5::DataSpace(H5S_SCALAR));
    a.write(st, v.c_str());
}

// Reads a fixed_string_attr(); refuses any other kind of attribute (a variable-length string
// among them: it is not read at all) and sizes above 64 KiB.
inline std::string read_fixed_string_attr(const H5::H5Object& obj, const char* name) {
    if (!obj.attrExists(name)) throw H5DataError(std::string("missing attribute ") + name);
    H5::Attribute a = obj.openAttribute(name);
    if (a.getTypeClass() != H5T_STRING)
        throw H5DataError(std::string("attribute ") + name + " is not a string");
    const H5::StrType st = a.getStrType();
    if (st.isVariableStr())
        throw H5DataError(std::string("attribute ") + name +
                          " is a variable-length string (not written by this format)");
    const std::size_t size = st.getSize();
    if (size == 0 || size > (std::size_t{1} << 16))
        throw H5DataError(std::string("attribute ") + name + " has an impossible size");
    std::vector<char> buf(size, '\0');
    a.read(st, buf.data());
    std::size_t len = 0;
    while (len < size && buf[len] != '\0') ++len;
    return std::string(buf.data(), len);
}

template <class T>
void scalar_attr(H5::H5Object& obj, const char* name, const T& v) {
    H5::Attribute a = obj.createAttribute(name, h5type<T>(), H5::DataSpace(H5S_SCALAR));
    a.write(h5type<T>(), &v);
}

template <class T>
T read_scalar_attr(const H5::H5Object& obj, const char* name) {
    if (!obj.attrExists(name)) throw H5DataError(std::string("missing attribute ") + name);
    T v{};
    obj.openAttribute(name).read(h5type<T>(), &v);
    return v;
}

// Creation properties without modification times: HDF5 stamps each object with the wall clock
// by default, so the same run wrote different bytes a second later. Files are a function of
// what they hold.
inline H5::DSetCreatPropList untimed_dataset() {
    H5::DSetCreatPropList pl;
    H5Pset_obj_track_times(pl.getId(), false);
    return pl;
}
inline H5::Group create_group(const H5::Group& parent, const char* name) {
    const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
    H5Pset_obj_track_times(gcpl, false);
    const hid_t id = H5Gcreate2(parent.getId(), name, H5P_DEFAULT, gcpl, H5P_DEFAULT);
    H5Pclose(gcpl);
    if (id < 0) throw H5DataError(std::string("cannot create group ") + name);
    H5::Group g(id);  // holds its own reference to the id
    H5Gclose(id);
    return g;
}

template <class T>
void write_array(H5::Group& g, const std::string& name, const std::vector<T>& v) {
    const hsize_t dims[1] = {v.size()};
    H5::DataSet d = g.createDataSet(name, h5type<T>(), H5::DataSpace(1, dims), untimed_dataset());
    if (!v.empty()) d.write(v.data(), h5type<T>());
}

template <class T>
void read_array(const H5::Group& g, const std::string& name, std::vector<T>& v) {
    if (!g.nameExists(name)) throw H5DataError("missing dataset " + name);
    H5::DataSet d = g.openDataSet(name);
    hsize_t dims[1] = {0};
    H5::DataSpace sp = d.getSpace();
    if (sp.getSimpleExtentNdims() != 1) throw H5DataError("dataset " + name + " is not 1-D");
    sp.getSimpleExtentDims(dims);
    if (d.getDataType().getSize() != sizeof(T))
        throw H5DataError("dataset " + name + " has the wrong type");
    // The writers store no filter, so a dataset's values fit in its file: a larger extent is a
    // damaged one, refused before it sizes an allocation (of terabytes, say).
    const hid_t file = H5Iget_file_id(d.getId());
    hsize_t file_bytes = 0;
    const bool sized = file >= 0 && H5Fget_filesize(file, &file_bytes) >= 0;
    if (file >= 0) H5Fclose(file);
    if (!sized || dims[0] > file_bytes / sizeof(T))
        throw H5DataError("dataset " + name + " claims more values than its file holds");
    v.resize(dims[0]);
    if (!v.empty()) d.read(v.data(), h5type<T>());
}

// Builds an HDF5 file in memory with `fill` and writes its bytes to `path` atomically
// (write_file_atomic). With `checksum`, also writes checksum_path(path) (files.hpp): the
// SHA-256 of the whole file, renamed into place after the file, so that a crash between the two
// renames leaves a file without its checksum (refused by readers), never a checksum naming a
// partial file. Throws OutputError.
void write_h5_atomic(const std::string& path, const std::function<void(H5::H5File&)>& fill,
                     bool checksum = false);

// Opens the HDF5 file whose bytes are `image` (already read and, where it has one, checked
// against its checksum): the library never opens a path, so it cannot block on one or read
// other bytes than those checked.
H5::H5File open_image(const std::string& image);

}  // namespace lsm::io
