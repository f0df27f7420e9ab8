#include "storage/xdmf_sidecar.hpp"

#include <cstdio>
#include <sstream>

namespace saltus::storage {

namespace {

constexpr const char* kGrains = "/particles/grains";

// A [1][N][3] window at `frame` of a [T][N][3] f8 dataset.
std::string frame_slab(const XdmfGrainsLayout& layout, std::size_t frame,
                       const std::string& element) {
  const std::size_t n = layout.particles;
  const std::size_t frames = layout.frame_times.size();
  std::ostringstream out;
  out << "<DataItem ItemType=\"HyperSlab\" Dimensions=\"1 " << n << " 3\" Type=\"HyperSlab\">"
      << "<DataItem Dimensions=\"3 3\" Format=\"XML\">" << frame << " 0 0 1 1 1 1 " << n
      << " 3</DataItem>"
      << "<DataItem Dimensions=\"" << frames << ' ' << n
      << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << layout.h5_file_name << ':'
      << kGrains << '/' << element << "/value</DataItem></DataItem>";
  return out.str();
}

std::string time_value(double t) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", t);
  return buffer;
}

}  // namespace

std::string grains_xdmf(const XdmfGrainsLayout& layout) {
  std::ostringstream out;
  out << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf "
         "Version=\"2.0\">\n"
      << " <Domain>\n";
  if (layout.frame_times.empty()) {
    out << "  <!-- no snapshot frames in " << layout.h5_file_name
        << " (output.snapshots false): nothing to draw -->\n";
  }
  out << "  <Grid Name=\"grains\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const std::size_t n = layout.particles;
  for (std::size_t t = 0; t < layout.frame_times.size(); ++t) {
    out << "   <Grid Name=\"frame" << t << "\" GridType=\"Uniform\"><Time Value=\""
        << time_value(layout.frame_times[t]) << "\"/>\n"
        << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
        << "\" NodesPerElement=\"1\"/>\n"
        << "    <Geometry GeometryType=\"XYZ\">" << frame_slab(layout, t, "position")
        << "</Geometry>\n";
    if (layout.has_velocity) {
      out << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">"
          << frame_slab(layout, t, "velocity") << "</Attribute>\n";
    }
    if (layout.has_diameter) {
      out << "    <Attribute Name=\"diameter\" AttributeType=\"Scalar\" Center=\"Node\"><DataItem "
             "Dimensions=\""
          << n << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << layout.h5_file_name
          << ':' << kGrains << "/diameter</DataItem></Attribute>\n";
    }
    out << "   </Grid>\n";
  }
  out << "  </Grid>\n </Domain>\n</Xdmf>\n";
  return out.str();
}

}  // namespace saltus::storage
