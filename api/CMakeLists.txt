# api/ — HTTP routes mapping requests to fit/ and storage/; api/json is the shared wire codec.
