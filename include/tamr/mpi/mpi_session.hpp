#pragma once
// MPI for the tamr executable (issue 18, docs/cluster.md; module `mpi`, TAMR_WITH_MPI): a
// process started by a launcher (mpirun, srun) joins MPI_COMM_WORLD, and the builders reach it
// through core/communicator.hpp. mpi.h stays inside this module.

#include <memory>
#include <string>

#include "tamr/core/communicator.hpp"

namespace tamr {

class MpiSession {
public:
    /// True when a launcher started this process (its environment names a rank: OpenMPI's
    /// OMPI_COMM_WORLD_SIZE, PMIx's PMIX_RANK, or PMI_RANK of Slurm and MPICH launchers).
    static bool launched();

    /// MPI_Init_thread (MPI_THREAD_FUNNELED: only the main thread calls MPI). Throws Error
    /// when MPI cannot start.
    MpiSession(int* argc, char*** argv);
    /// MPI_Finalize.
    ~MpiSession();
    MpiSession(const MpiSession&) = delete;
    MpiSession& operator=(const MpiSession&) = delete;

    Communicator& world() { return *world_; }

    /// Ends every rank of the job with `code` (MPI_Abort): what a failed rank does, so that the
    /// others do not wait for it forever.
    [[noreturn]] static void abort(int code);

private:
    std::unique_ptr<Communicator> world_;
};

}  // namespace tamr
