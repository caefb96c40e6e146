# Finds Debian's libopenvdb-dev (its own FindOpenVDB.cmake pulls in optional
# components this project does not use); defines OpenVDB::openvdb.
find_path(OpenVDBLib_INCLUDE_DIR openvdb/openvdb.h)
find_library(OpenVDBLib_LIBRARY NAMES openvdb)
find_library(OpenVDBLib_IMATH_LIBRARY NAMES Imath-3_1 Imath)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(OpenVDBLib REQUIRED_VARS OpenVDBLib_LIBRARY OpenVDBLib_IMATH_LIBRARY OpenVDBLib_INCLUDE_DIR)
if(OpenVDBLib_FOUND AND NOT TARGET OpenVDB::openvdb)
  add_library(OpenVDB::openvdb UNKNOWN IMPORTED)
  set_target_properties(OpenVDB::openvdb PROPERTIES
    IMPORTED_LOCATION "${OpenVDBLib_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${OpenVDBLib_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "TBB::tbb;${OpenVDBLib_IMATH_LIBRARY}")
endif()
