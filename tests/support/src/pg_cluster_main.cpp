// pg_cluster — the ctest fixture that gives one test run one PostgreSQL server.
//
//   pg_cluster start FILE   starts a private cluster (magcal/pg_cluster.hpp) and writes its
//                           coordinates to FILE; tests find FILE through MAGCAL_TEST_PG_CLUSTER.
//                           Without PostgreSQL installed it writes "unavailable: <why>" and
//                           succeeds (the tests then skip, saying why); if PostgreSQL is installed
//                           but does not start it fails (the tests then fail, saying why).
//   pg_cluster stop FILE    stops that cluster and removes its folder and FILE. ctest runs it
//                           after the last test that needs the server, also when tests failed.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include "magcal/pg_cluster.hpp"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: pg_cluster start|stop FILE\n";
    return 2;
  }
  const std::string action = argv[1], file = argv[2];
  if (action == "start") {
    std::string error;
    std::unique_ptr<magcal::test::PgCluster> cluster = magcal::test::PgCluster::start(&error);
    std::ofstream out(file, std::ios::trunc);
    if (!cluster) {
      out << "unavailable: " << error << "\n";
      std::cerr << "pg_cluster: " << error << "\n";
      return magcal::test::PgCluster::not_installed(error) ? 0 : 1;
    }
    cluster->keep_running();
    out << cluster->coordinates() << "\n";
    std::cout << "PostgreSQL test cluster in " << cluster->folder() << ", port " << cluster->port()
              << "\n";
    return 0;
  }
  if (action == "stop") {
    std::ifstream in(file);
    std::stringstream text;
    text << in.rdbuf();
    {
      std::unique_ptr<magcal::test::PgCluster> cluster =
          magcal::test::PgCluster::attach(text.str(), /*owned=*/true);
    }  // stopped and removed here
    std::error_code ignored;
    std::filesystem::remove(file, ignored);
    return 0;
  }
  std::cerr << "pg_cluster: unknown action " << action << "\n";
  return 2;
}
