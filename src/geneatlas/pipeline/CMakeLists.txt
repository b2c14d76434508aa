find_package(MPI REQUIRED COMPONENTS C)
geneatlas_add_module(pipeline
  SOURCES progress.cpp ingest.cpp processor.cpp recount.cpp cluster_messages.cpp cluster.cpp
  DEPS geneatlas::store geneatlas::fit geneatlas::image MPI::MPI_C Threads::Threads)
# The C API only: mpi.h would otherwise pull in the deprecated C++ bindings (libmpi_cxx).
target_compile_definitions(geneatlas_pipeline PUBLIC OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
