#pragma once
// The one small exception hierarchy of tamr (DESIGN.md, "Conventions"; STYLE.md, "Errors").
// Library code throws these on bad input from a user or a file; it never exits or aborts.
// A broken precondition of our own code is a bug and is an assert, not one of these.

#include <stdexcept>
#include <string>

namespace tamr {

/// Base of every error tamr throws on bad input. what() names the file, parameter or
/// value that was wrong and what was expected.
class Error : public std::runtime_error {
public:
    explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A parameter out of its range or inconsistent with others (ranks above a dimension, zero dims).
class InvalidArgument : public Error {
public:
    using Error::Error;
};

/// A file whose contents do not follow its format (bad magic, sizes that do not match).
class FormatError : public Error {
public:
    using Error::Error;
};

/// The operating system refused a read or write (missing file, full disk).
class IoError : public Error {
public:
    using Error::Error;
};

/// A file or folder that does not exist (a missing volume, container, data file, TIFF stack, or
/// the folder of an output): an IoError a caller may tell apart (Python's FileNotFoundError).
class NotFound : public IoError {
public:
    using IoError::IoError;
};

/// A numerical routine (LAPACK) reported failure, e.g. an SVD that did not converge.
class NumericalError : public Error {
public:
    using Error::Error;
};

/// A feature this build was configured without (a CMake option such as TAMR_WITH_HDF5 was OFF).
/// what() names the option that enables it.
class Unsupported : public Error {
public:
    using Error::Error;
};

}  // namespace tamr
