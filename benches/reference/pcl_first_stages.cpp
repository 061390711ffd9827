// The reference side of the detector comparison (issue #14): PCL 1.13's
// integral-image normals, region growing and organized edges on one
// organized cloud, one thread, each stage timed. Prints one JSON line.
//
// Parameters as the comparison fixes them: normals COVARIANCE_MATRIX, max
// depth change 0.02, smoothing 10; region growing K = 30, 3 degrees,
// curvature 1.0, min 50 points; OrganizedEdgeFromRGBNormals, all five edge
// types. Build and run: benches/reference/run.sh.

#include <pcl/features/integral_image_normal.h>
#include <pcl/features/organized_edge_detection.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/region_growing.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

using Point = pcl::PointXYZRGBA;

static double ms_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s ORGANIZED.pcd\n", argv[0]);
    return 2;
  }
  pcl::PointCloud<Point>::Ptr cloud(new pcl::PointCloud<Point>);
  if (pcl::io::loadPCDFile<Point>(argv[1], *cloud) != 0 || !cloud->isOrganized()) {
    std::fprintf(stderr, "%s: not a readable organized PCD\n", argv[1]);
    return 2;
  }

  auto t = std::chrono::steady_clock::now();
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::IntegralImageNormalEstimation<Point, pcl::Normal> ne;
  ne.setNormalEstimationMethod(ne.COVARIANCE_MATRIX);
  ne.setMaxDepthChangeFactor(0.02f);
  ne.setNormalSmoothingSize(10.0f);
  ne.setInputCloud(cloud);
  ne.compute(*normals);
  const double normals_ms = ms_since(t);

  t = std::chrono::steady_clock::now();
  pcl::IndicesPtr valid(new pcl::Indices);
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    const auto& p = (*cloud)[i];
    const auto& n = (*normals)[i];
    if (std::isfinite(p.z) && std::isfinite(n.normal_x)) valid->push_back(static_cast<int>(i));
  }
  pcl::search::Search<Point>::Ptr tree(new pcl::search::KdTree<Point>);
  pcl::RegionGrowing<Point, pcl::Normal> rg;
  rg.setMinClusterSize(50);
  rg.setNumberOfNeighbours(30);
  rg.setSmoothnessThreshold(3.0f / 180.0f * static_cast<float>(M_PI));
  rg.setCurvatureThreshold(1.0f);
  rg.setSearchMethod(tree);
  rg.setInputCloud(cloud);
  rg.setIndices(valid);
  rg.setInputNormals(normals);
  std::vector<pcl::PointIndices> clusters;
  rg.extract(clusters);
  const double region_ms = ms_since(t);

  t = std::chrono::steady_clock::now();
  pcl::OrganizedEdgeFromRGBNormals<Point, pcl::Normal, pcl::Label> oed;
  oed.setInputNormals(normals);
  oed.setInputCloud(cloud);
  oed.setDepthDisconThreshold(0.02f);
  oed.setMaxSearchNeighbors(50);
  oed.setEdgeType(oed.EDGELABEL_NAN_BOUNDARY | oed.EDGELABEL_OCCLUDING | oed.EDGELABEL_OCCLUDED |
                  oed.EDGELABEL_HIGH_CURVATURE | oed.EDGELABEL_RGB_CANNY);
  pcl::PointCloud<pcl::Label> labels;
  std::vector<pcl::PointIndices> edges;
  oed.compute(labels, edges);
  const double edges_ms = ms_since(t);

  std::size_t edge_points = 0;
  for (const auto& e : edges) edge_points += e.indices.size();
  std::printf(
      "{\"normals_ms\": %.2f, \"region_growing_ms\": %.2f, \"edges_ms\": %.2f, \"total_ms\": %.2f, "
      "\"valid_points\": %zu, \"segments\": %zu, \"edge_points\": %zu}\n",
      normals_ms, region_ms, edges_ms, normals_ms + region_ms + edges_ms, valid->size(),
      clusters.size(), edge_points);
  return 0;
}
