# storage/ — SQLite persistence (magcal/storage.hpp). No HTTP, no Eigen.
