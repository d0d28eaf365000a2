# Sourced by the scripts: lets OpenMPI run as root (CI and containers) and on few cores.
if [ "$(id -u)" -eq 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
export OMPI_MCA_rmaps_base_oversubscribe=1
# Avoid the "no network interface" noise and slow start-up on machines without a network:
# shared memory only, and the ob1 messaging layer without probing the fabric libraries
# (cm's ofi/psm probes took 0.2 s of every 2-rank start here).
export OMPI_MCA_btl="self,vader"
export OMPI_MCA_pml=ob1
export HDF5_USE_FILE_LOCKING=FALSE
export OMPI_MCA_mpi_yield_when_idle=1
